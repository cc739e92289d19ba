/* netguard.c -- header timeouts, idle and rate limits, lingering closes (see netguard.h). */
#include "service/netguard.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "util/alloc.h"
#include "service/metrics.h"

/* The 408, written whole by the guard: the connection has sent no complete
 * request, so libmicrohttpd has nothing queued on it. */
#define BODY_408                                                                      \
    "{\"type\":\"urn:phongd:problem:request-timeout\",\"title\":\"Request timeout\","        \
    "\"status\":408,\"detail\":\"the request line and headers took too long\",\"pointer\":\"\"}"
#define BODY_408_LEN 151 /* strlen(BODY_408), checked in netguard_start */
#define STR_(x) #x
#define STR(x) STR_(x)
static const char TIMEOUT_408[] = "HTTP/1.1 408 Request Timeout\r\n"
                                  "Content-Type: application/problem+json\r\n"
                                  "Content-Length: " STR(BODY_408_LEN) "\r\n"
                                  "Connection: close\r\n\r\n" BODY_408;

struct lingering {
    int fd;
    bool eof; /* the peer has closed its side */
    double until;
    char out[2048];
    size_t off, n; /* out[off..n) still to write */
};

struct netguard {
    struct netguard_config cfg;
    pthread_mutex_t mu;
    struct netguard_conn *head, *tail; /* in the order of their start */
    unsigned nconn;
    struct lingering *lg;                 /* max_linger slots, fd -1 = free */
    unsigned nlg;
    int wake[2];                       /* a pipe: a new linger, or stop */
    bool stopping;
    pthread_t thread;
};

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* Under g->mu: ends c (the guard's decision), with a 408 when it was still
 * reading headers over plain TCP. */
static void close_conn(struct netguard_conn *c, bool with_408)
{
    if (with_408 && !c->tls) {
        ssize_t w = send(c->fd, TIMEOUT_408, sizeof TIMEOUT_408 - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
        (void)w;
    }
    /* libmicrohttpd reads the end of the stream and frees the connection */
    shutdown(c->fd, SHUT_RDWR);
}

static void sweep(struct netguard *g, double t)
{
    const struct netguard_config *cf = &g->cfg;
    pthread_mutex_lock(&g->mu);
    /* over --max-connections, the oldest slow headers make room (the list is
     * in the order the connections came) */
    long over = cf->max_conns ? (long)g->nconn - (long)cf->max_conns : 0;
    for (struct netguard_conn *c = g->head; c && over > 0; c = c->next) {
        int p = atomic_load(&c->phase);
        if (p != NETGUARD_HEADERS || t - c->since < 0.5) continue;
        if (!atomic_compare_exchange_strong(&c->phase, &p, NETGUARD_CLOSED)) continue;
        metrics_header_timeout();
        close_conn(c, true);
        over--;
    }
    for (struct netguard_conn *c = g->head; c; c = c->next) {
        int p = atomic_load(&c->phase);
        if (p == NETGUARD_HEADERS || p == NETGUARD_IDLE) {
            double limit = p == NETGUARD_HEADERS ? cf->header_timeout : cf->idle_timeout;
            if (limit <= 0 || t - c->since < limit) continue;
            if (!atomic_compare_exchange_strong(&c->phase, &p, NETGUARD_CLOSED)) continue;
            if (p == NETGUARD_HEADERS) metrics_header_timeout();
            close_conn(c, p == NETGUARD_HEADERS);
        } else if ((p == NETGUARD_BODY || p == NETGUARD_SEND) && cf->min_rate) {
            if (t - c->window_start < cf->window) continue;
            uint64_t moved = atomic_exchange(&c->bytes, 0);
            double need = (double)cf->min_rate * (t - c->window_start);
            c->window_start = t;
            if ((double)moved >= need) continue;
            if (!atomic_compare_exchange_strong(&c->phase, &p, NETGUARD_CLOSED)) continue;
            metrics_slow_client(p == NETGUARD_BODY);
            /* what the kernel still holds for a client this slow is thrown
             * away at the close (a reset), not kept until it is read */
            struct linger lg = {1, 0};
            setsockopt(c->fd, SOL_SOCKET, SO_LINGER, &lg, sizeof lg);
            close_conn(c, false);
        }
    }
    pthread_mutex_unlock(&g->mu);
}

/* One pass over the lingering sockets after poll: write, drain, close. */
static void linger_step(struct netguard *g, struct pollfd *pf, unsigned *map, unsigned n, double t)
{
    for (unsigned k = 0; k < n; k++) {
        struct lingering *l = &g->lg[map[k]];
        bool done = t >= l->until;
        if (!done && (pf[k].revents & POLLOUT) && l->off < l->n) {
            ssize_t w = send(l->fd, l->out + l->off, l->n - l->off, MSG_NOSIGNAL | MSG_DONTWAIT);
            if (w > 0) {
                l->off += (size_t)w;
                if (l->off == l->n) shutdown(l->fd, SHUT_WR);
            } else if (w < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
                done = true;
            }
        }
        if (!done && (pf[k].revents & POLLERR)) done = true;
        if (!done && !l->eof && (pf[k].revents & (POLLIN | POLLHUP))) {
            char sink[16384];
            for (int i = 0; i < 8; i++) {
                ssize_t got = recv(l->fd, sink, sizeof sink, MSG_DONTWAIT);
                if (got > 0) continue;
                if (got == 0) l->eof = true;
                else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) done = true;
                break;
            }
        }
        /* the peer has read what it will read once it closes, and nothing is left to send */
        if (l->eof && l->off == l->n) done = true;
        if (done) {
            close(l->fd);
            l->fd = -1;
            g->nlg--;
        }
    }
}

static void *guard_main(void *arg)
{
    struct netguard *g = arg;
    unsigned cap = g->cfg.max_linger + 1;
    struct pollfd *pf = mem_alloc(cap * sizeof *pf);
    unsigned *map = mem_alloc(cap * sizeof *map);
    double next_sweep = now();
    for (;;) {
        pthread_mutex_lock(&g->mu);
        bool stop = g->stopping;
        unsigned n = 0;
        if (pf && map) {
            pf[n] = (struct pollfd){g->wake[0], POLLIN, 0};
            map[n++] = 0;
            for (unsigned i = 0; i < g->cfg.max_linger; i++) {
                struct lingering *l = &g->lg[i];
                if (l->fd < 0) continue;
                pf[n] = (struct pollfd){l->fd,
                                        (short)((l->eof ? 0 : POLLIN) | (l->off < l->n ? POLLOUT : 0)), 0};
                map[n++] = i;
            }
        }
        pthread_mutex_unlock(&g->mu);
        if (stop) break;
        double t = now();
        int wait_ms = (int)((next_sweep - t) * 1e3);
        if (wait_ms < 0) wait_ms = 0;
        if (pf && map) {
            int pr = poll(pf, n, wait_ms);
            if (pr > 0 && (pf[0].revents & POLLIN)) {
                char v[64];
                ssize_t r = read(g->wake[0], v, sizeof v);
                (void)r;
            }
        } else {
            struct timespec ts = {0, (long)wait_ms * 1000000L};
            nanosleep(&ts, NULL);
        }
        t = now();
        pthread_mutex_lock(&g->mu);
        /* only this thread frees a linger slot, so the slots polled are still the same */
        if (pf && map && n > 1) linger_step(g, pf + 1, map + 1, n - 1, t);
        pthread_mutex_unlock(&g->mu);
        if (t >= next_sweep) {
            sweep(g, t);
            next_sweep = t + NETGUARD_PERIOD_MS / 1e3;
        }
    }
    mem_free(pf);
    mem_free(map);
    return NULL;
}

struct netguard *netguard_start(const struct netguard_config *cfg, char *err, size_t errlen)
{
    if (strlen(BODY_408) != BODY_408_LEN) {
        snprintf(err, errlen, "netguard: BODY_408_LEN is not the 408's length");
        return NULL;
    }
    struct netguard *g = mem_calloc(1, sizeof *g);
    if (!g) goto nomem;
    g->cfg = *cfg;
    if (g->cfg.window <= 0) g->cfg.window = 1;
    g->lg = mem_calloc(g->cfg.max_linger ? g->cfg.max_linger : 1, sizeof *g->lg);
    if (!g->lg) goto nomem;
    for (unsigned i = 0; i < g->cfg.max_linger; i++) g->lg[i].fd = -1;
    if (pipe(g->wake) != 0) {
        snprintf(err, errlen, "pipe: %s", strerror(errno));
        mem_free(g->lg);
        mem_free(g);
        return NULL;
    }
    for (int i = 0; i < 2; i++) {
        fcntl(g->wake[i], F_SETFL, O_NONBLOCK);
        fcntl(g->wake[i], F_SETFD, FD_CLOEXEC);
    }
    pthread_mutex_init(&g->mu, NULL);
    int rc = pthread_create(&g->thread, NULL, guard_main, g);
    if (rc) {
        snprintf(err, errlen, "cannot start the connection guard: %s", strerror(rc));
        close(g->wake[0]);
        close(g->wake[1]);
        pthread_mutex_destroy(&g->mu);
        mem_free(g->lg);
        mem_free(g);
        return NULL;
    }
    return g;
nomem:
    if (g) mem_free(g->lg);
    mem_free(g);
    snprintf(err, errlen, "out of memory");
    return NULL;
}

void netguard_add(struct netguard *g, struct netguard_conn *c, int fd, bool tls)
{
    double t = now();
    atomic_init(&c->phase, NETGUARD_HEADERS);
    atomic_init(&c->bytes, 0);
    c->fd = fd;
    c->tls = tls;
    c->since = c->window_start = t;
    pthread_mutex_lock(&g->mu);
    c->next = NULL;
    c->prev = g->tail;
    if (g->tail) g->tail->next = c;
    else g->head = c;
    g->tail = c;
    g->nconn++;
    pthread_mutex_unlock(&g->mu);
}

void netguard_remove(struct netguard *g, struct netguard_conn *c)
{
    if (c->fd < 0) return;
    pthread_mutex_lock(&g->mu);
    if (c->prev) c->prev->next = c->next;
    else g->head = c->next;
    if (c->next) c->next->prev = c->prev;
    else g->tail = c->prev;
    g->nconn--;
    pthread_mutex_unlock(&g->mu);
    c->fd = -1;
}

bool netguard_phase(struct netguard *g, struct netguard_conn *c, enum netguard_phase p)
{
    if (c->fd < 0) return true;
    pthread_mutex_lock(&g->mu);
    int old = atomic_load(&c->phase);
    bool ok = old != NETGUARD_CLOSED;
    if (ok) {
        c->since = c->window_start = now();
        atomic_store(&c->bytes, 0);
        atomic_store(&c->phase, p);
    }
    pthread_mutex_unlock(&g->mu);
    return ok;
}

void netguard_bytes(struct netguard_conn *c, size_t n)
{
    atomic_fetch_add(&c->bytes, n);
}

bool netguard_evict(struct netguard *g, double min_age)
{
    double t = now();
    bool found = false;
    pthread_mutex_lock(&g->mu);
    for (struct netguard_conn *c = g->head; c && !found; c = c->next) {
        int p = atomic_load(&c->phase);
        if (p != NETGUARD_HEADERS || t - c->since < min_age) continue;
        if (!atomic_compare_exchange_strong(&c->phase, &p, NETGUARD_CLOSED)) continue;
        metrics_header_timeout();
        close_conn(c, true);
        found = true;
    }
    pthread_mutex_unlock(&g->mu);
    return found;
}

void netguard_linger(struct netguard *g, int fd, const char *pending, size_t n)
{
    if (fd < 0) return;
    pthread_mutex_lock(&g->mu);
    struct lingering *l = NULL;
    if (!g->stopping && g->nlg < g->cfg.max_linger && n <= sizeof l->out)
        for (unsigned i = 0; i < g->cfg.max_linger && !l; i++)
            if (g->lg[i].fd < 0) l = &g->lg[i];
    if (l) {
        l->fd = fd;
        l->until = now() + NETGUARD_LINGER_S;
        if (n) memcpy(l->out, pending, n);
        l->off = 0;
        l->n = n;
        l->eof = false;
        g->nlg++;
    }
    pthread_mutex_unlock(&g->mu);
    if (!l) {
        close(fd);
        return;
    }
    /* a full pipe already wakes the guard */
    ssize_t w = write(g->wake[1], "", 1);
    (void)w;
}

void netguard_stop(struct netguard *g)
{
    if (!g) return;
    pthread_mutex_lock(&g->mu);
    g->stopping = true;
    pthread_mutex_unlock(&g->mu);
    ssize_t w = write(g->wake[1], "", 1);
    (void)w;
    pthread_join(g->thread, NULL);
    for (unsigned i = 0; i < g->cfg.max_linger; i++)
        if (g->lg[i].fd >= 0) close(g->lg[i].fd);
    close(g->wake[0]);
    close(g->wake[1]);
    pthread_mutex_destroy(&g->mu);
    mem_free(g->lg);
    mem_free(g);
}
