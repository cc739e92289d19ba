/* watchdog.c -- the thread that sets cancellation flags (see watchdog.h). */
#define _GNU_SOURCE /* POLLRDHUP */
#include "service/watchdog.h"

#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "util/alloc.h"

struct watchdog {
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t wake;          /* an entry was added, or stop */
    bool stop;
    bool sleeping;                /* waiting on wake: an add must signal it */
    double idle_after;            /* watchdog_on_idle: seconds, 0 = never */
    void (*on_idle)(void *);
    void *idle_arg;
    struct watchdog_entry *head;  /* the entries, under lock */
    int cancel_all;               /* watchdog_cancel_all: the flag of every entry from now */
    uint64_t snap;                /* the current poll round */
    struct pollfd *pfd;           /* that round's sockets, the thread's own */
    size_t cap;
};

double watchdog_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* One turn of the idle list (called with the lock held, returns with it
 * held). Nothing to watch: keep looking every period for a while before
 * sleeping until an add signals. Under steady traffic the list empties
 * between requests, and waking this thread for each one would cost every
 * request a futex wake and another core's wake-up; in the linger an add is
 * only a list insert. *idle_since: when the list became empty; *idle_done:
 * on_idle has run in this idle spell. */
static void idle_turn(struct watchdog *w, double *idle_since, bool *idle_done)
{
    double now = watchdog_now();
    if (*idle_since == 0) *idle_since = now;
    if (now - *idle_since < WATCHDOG_LINGER_S) {
        pthread_mutex_unlock(&w->lock);
        struct timespec t = {0, WATCHDOG_PERIOD_MS * 1000000L};
        nanosleep(&t, NULL);
        pthread_mutex_lock(&w->lock);
        return;
    }
    w->sleeping = true;
    if (w->on_idle && w->idle_after > 0 && !*idle_done) {
        /* the rest of the idle spell (wake is on CLOCK_MONOTONIC,
         * watchdog_now's clock), then on_idle once */
        double at = *idle_since + w->idle_after;
        struct timespec ts = {(time_t)at, (long)((at - (double)(time_t)at) * 1e9)};
        int r = 0;
        while (!w->stop && !w->head && r != ETIMEDOUT)
            r = pthread_cond_timedwait(&w->wake, &w->lock, &ts);
        if (!w->stop && !w->head) {
            pthread_mutex_unlock(&w->lock);
            w->on_idle(w->idle_arg);
            pthread_mutex_lock(&w->lock);
        }
        *idle_done = true;
    } else {
        pthread_cond_wait(&w->wake, &w->lock);
    }
    w->sleeping = false;
}

/* This round's sockets into w->pfd: the entries not yet flagged (lock
 * held). Returns how many. */
static size_t gather(struct watchdog *w)
{
    size_t n = 0;
    for (struct watchdog_entry *e = w->head; e; e = e->next) n++;
    if (n > w->cap) {
        struct pollfd *p = mem_realloc(w->pfd, n * sizeof *p);
        if (p) {
            w->pfd = p;
            w->cap = n;
        }
    }
    w->snap++;
    size_t m = 0;
    for (struct watchdog_entry *e = w->head; e && m < w->cap; e = e->next) {
        if (e->fd < 0 || atomic_load(&e->flag)) continue;
        e->snap = w->snap;
        e->slot = (unsigned)m;
        w->pfd[m].fd = e->fd;
        w->pfd[m].events = POLLRDHUP; /* POLLHUP and POLLERR come anyway */
        w->pfd[m].revents = 0;
        m++;
    }
    return m;
}

/* Flags the entries whose socket hung up in this round's m polled ones, or
 * whose deadline has passed (lock held). */
static void flag_due(struct watchdog *w, size_t m)
{
    double now = watchdog_now();
    for (struct watchdog_entry *e = w->head; e; e = e->next) {
        if (atomic_load(&e->flag)) continue;
        if (m && e->snap == w->snap && e->slot < m &&
            (w->pfd[e->slot].revents & (POLLRDHUP | POLLHUP | POLLERR)))
            atomic_store(&e->flag, WATCHDOG_GONE);
        else if (e->deadline > 0 && now >= e->deadline)
            atomic_store(&e->flag, WATCHDOG_DEADLINE);
    }
}

static void *run(void *arg)
{
    struct watchdog *w = arg;
    pthread_mutex_lock(&w->lock);
    double idle_since = 0; /* when the list last became empty; 0 while it is not */
    bool idle_done = false; /* on_idle has run in this idle spell */
    while (!w->stop) {
        if (!w->head) {
            idle_turn(w, &idle_since, &idle_done);
            continue;
        }
        idle_since = 0;
        idle_done = false;
        size_t m = gather(w);
        pthread_mutex_unlock(&w->lock);
        /* An fd whose entry is removed meanwhile may be closed (POLLNVAL)
         * or even reused: its result is ignored in flag_due, since the
         * entry is no longer in the list. */
        if (m) {
            /* a hang-up ends the wait at once; its entry is flagged below
             * and left out of the next round, so nothing spins */
            int r = poll(w->pfd, m, WATCHDOG_PERIOD_MS);
            if (r < 0 && errno != EINTR) m = 0;
        }
        struct timespec t = {0, WATCHDOG_PERIOD_MS * 1000000L};
        if (!m) nanosleep(&t, NULL);
        pthread_mutex_lock(&w->lock);
        flag_due(w, m);
    }
    pthread_mutex_unlock(&w->lock);
    return NULL;
}

struct watchdog *watchdog_start(char *err, size_t errlen)
{
    struct watchdog *w = mem_calloc(1, sizeof *w);
    if (!w) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    pthread_mutex_init(&w->lock, NULL);
    /* on the deadlines' clock: the idle wait is timed on it */
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&w->wake, &ca);
    pthread_condattr_destroy(&ca);
    int rc = pthread_create(&w->thread, NULL, run, w);
    if (rc != 0) {
        snprintf(err, errlen, "cannot start the watchdog thread: %s", strerror(rc));
        pthread_cond_destroy(&w->wake);
        pthread_mutex_destroy(&w->lock);
        mem_free(w);
        return NULL;
    }
    return w;
}

void watchdog_on_idle(struct watchdog *w, double after_s, void (*fn)(void *), void *arg)
{
    pthread_mutex_lock(&w->lock);
    w->idle_after = after_s;
    w->on_idle = fn;
    w->idle_arg = arg;
    pthread_cond_signal(&w->wake);
    pthread_mutex_unlock(&w->lock);
}

void watchdog_add(struct watchdog *w, struct watchdog_entry *e, int fd, double deadline)
{
    atomic_init(&e->flag, 0);
    e->fd = fd;
    e->deadline = deadline;
    e->snap = 0;
    e->slot = 0;
    e->prev = NULL;
    pthread_mutex_lock(&w->lock);
    if (w->cancel_all) atomic_store(&e->flag, w->cancel_all);
    e->next = w->head;
    if (w->head) w->head->prev = e;
    w->head = e;
    if (w->sleeping) pthread_cond_signal(&w->wake);
    pthread_mutex_unlock(&w->lock);
}

void watchdog_cancel_all(struct watchdog *w, int why)
{
    pthread_mutex_lock(&w->lock);
    w->cancel_all = why;
    for (struct watchdog_entry *e = w->head; e; e = e->next) atomic_store(&e->flag, why);
    pthread_mutex_unlock(&w->lock);
}

int watchdog_remove(struct watchdog *w, struct watchdog_entry *e)
{
    pthread_mutex_lock(&w->lock);
    if (e->prev) e->prev->next = e->next;
    else w->head = e->next;
    if (e->next) e->next->prev = e->prev;
    e->prev = e->next = NULL;
    int why = atomic_load(&e->flag);
    pthread_mutex_unlock(&w->lock);
    return why;
}

void watchdog_stop(struct watchdog *w)
{
    if (!w) return;
    pthread_mutex_lock(&w->lock);
    w->stop = true;
    pthread_cond_signal(&w->wake);
    pthread_mutex_unlock(&w->lock);
    pthread_join(w->thread, NULL);
    pthread_cond_destroy(&w->wake);
    pthread_mutex_destroy(&w->lock);
    mem_free(w->pfd);
    mem_free(w);
}
