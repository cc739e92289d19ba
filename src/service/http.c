/* http.c -- the libmicrohttpd side of the daemon (see http.h): everything
 * about a request that needs the socket or the server's state, and so the
 * refusals decided before a request reaches handler.c: the token (401), the
 * body and URL limits (413, 414), --max-connections and --max-inflight (503),
 * the deadline and the client gone (the watchdog). What to answer a request
 * that gets through is handler.c's. */
#include "service/http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <gnutls/gnutls.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "util/alloc.h"
#include "util/body.h"
#include "util/pool.h"
#include "service/cache.h"
#include "service/handler.h"
#include "service/metrics.h"
#include "service/watchdog.h"
#include "service/auth.h"

struct http_server {
    struct MHD_Daemon *d;
    struct config cfg;
    struct handler_env env;   /* the template; draining is read from below */
    unsigned port;
    atomic_bool draining;
    atomic_int inflight;      /* requests past their headers, not yet completed */
    atomic_int heavy;         /* of those, renders and intensities: --max-inflight bounds these */
    atomic_int connections;   /* open connections */
    atomic_int fresh;         /* connections that have not yet sent a request */
    struct pool *pool;        /* render and PNG workers shared by every request (or NULL) */
    MHD_socket quiesced_fd;   /* the listening socket after MHD_quiesce_daemon */
    bool quiesced;
    struct cache *cache;      /* the response cache, NULL when --cache-bytes 0 */
    struct watchdog *wd;      /* deadlines and clients gone, of the heavy requests */
    struct auth *auth;        /* the tokens of --auth-token-file, NULL = open */
    char *tls_cert, *tls_key; /* PEM, NUL-terminated, while the daemon runs (HTTPS) */
    size_t tls_key_len;
};

/* The state of one request, MHD's *con_cls. */
struct req {
    struct body body;
    double t0;
    bool inflight;  /* counted in server->inflight */
    bool heavy;     /* counted in server->heavy */
    bool answered;  /* a response is queued: ignore further upload data */
    int status;     /* of the queued response, 0 = none */
    size_t bytes;   /* its body length */
    uint64_t pixels;
    enum handler_endpoint ep;
    char method[16];
    char path[200];
    bool started;   /* on_request has seen the headers (phase 1 is over) */
    size_t url_len; /* the request-target's bytes as sent (on_uri) */
    char *query;    /* its raw query string, after '?'; NULL if none or too long */
    struct watchdog_entry wde; /* while a heavy request is worked on */
    struct http_server *srv;
};

/* The flag of a request whose deadline passed before its work began. */
/* watchdog_on_idle's callback: the daemon has been idle a while. */
static void release_memory(void *arg)
{
    (void)arg;
    mem_release_idle();
}

static atomic_int expired = 1;

/* The state of a request whose own state could not be allocated: it is
 * answered with a static 500 and ignored from then on. */
static struct req oom_req;
static const char OOM_PROBLEM[] =
    "{\"type\":\"urn:phongd:problem:internal\",\"title\":\"Internal server error\","
    "\"status\":500,\"detail\":\"out of memory\",\"pointer\":\"\"}";

/* A connection's state, MHD's socket context (MHD_OPTION_NOTIFY_CONNECTION). */
struct conn {
    bool used; /* has sent a request; until then it counts in server->fresh */
};

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static ssize_t no_content(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)cls;
    (void)pos;
    (void)buf;
    (void)max;
    return MHD_CONTENT_READER_END_OF_STREAM;
}

/* Queues rs as the response (taking its body) and records what the access
 * log and the metrics need. close: add Connection: close. */
static enum MHD_Result respond(struct http_server *s, struct MHD_Connection *c, struct req *r,
                               struct handler_response *rs, bool close)
{
    struct MHD_Response *resp;
    if (rs->status == 304)
        /* no Content-Length: RFC 9110 §8.6 allows one in a 304 only if it is
         * the 200's, which is not known without the render. MHD 0.9.75 writes
         * one for every buffer response, so the 304 is a response of unknown
         * size, whose body MHD never sends (HTTP/1.1 clients see
         * Transfer-Encoding: chunked, which RFC 9112 §6.1 allows on a 304) */
        resp = MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 64, &no_content, NULL, NULL);
    else if (rs->body_static || rs->body_len == 0)
        resp = MHD_create_response_from_buffer(
            rs->body_len, rs->body ? rs->body : (char *)(uintptr_t)"", MHD_RESPMEM_PERSISTENT);
    else
        resp = MHD_create_response_from_buffer_with_free_callback(rs->body_len, rs->body,
                                                                  &mem_free);
    if (!resp) {
        handler_response_free(rs);
        return MHD_NO;
    }
    if (!rs->body_static && rs->body_len == 0) handler_response_free(rs);
    /* the response owns the body now (freed by MHD through mem_free) */
    rs->body = NULL;
    rs->body_static = false;
    /* 204 and 304 have no content to type */
    if (rs->status != 204 && rs->status != 304)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, rs->content_type);
    if (rs->allow[0]) MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, rs->allow);
    if (rs->etag[0]) MHD_add_response_header(resp, MHD_HTTP_HEADER_ETAG, rs->etag);
    if (rs->cache_control)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CACHE_CONTROL, rs->cache_control);
    handler_cors(&s->env, MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Origin"), rs);
    if (rs->cors_origin[0]) {
        MHD_add_response_header(resp, "Access-Control-Allow-Origin", rs->cors_origin);
        if (rs->preflight) {
            MHD_add_response_header(resp, "Access-Control-Allow-Methods", rs->allow);
            MHD_add_response_header(resp, "Access-Control-Allow-Headers",
                                    HANDLER_CORS_ALLOW_HEADERS);
            MHD_add_response_header(resp, "Access-Control-Max-Age", HANDLER_CORS_MAX_AGE);
        } else {
            MHD_add_response_header(resp, "Access-Control-Expose-Headers",
                                    HANDLER_CORS_EXPOSE_HEADERS);
        }
    }
    if (rs->cors_vary) MHD_add_response_header(resp, MHD_HTTP_HEADER_VARY, "Origin");
    if (rs->retry_after) {
        char ra[16];
        snprintf(ra, sizeof ra, "%u", rs->retry_after);
        MHD_add_response_header(resp, MHD_HTTP_HEADER_RETRY_AFTER, ra);
    }
    if (rs->server_timing[0]) MHD_add_response_header(resp, "Server-Timing", rs->server_timing);
    if (rs->csp) MHD_add_response_header(resp, "Content-Security-Policy", rs->csp);
    if (rs->www_authenticate[0])
        MHD_add_response_header(resp, MHD_HTTP_HEADER_WWW_AUTHENTICATE, rs->www_authenticate);
    if (close || atomic_load(&s->draining))
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONNECTION, "close");
    r->answered = true;
    r->status = rs->status;
    r->bytes = rs->body_len;
    r->pixels = rs->pixels_shaded;
    if (rs->endpoint != HANDLER_EP_COUNT) r->ep = rs->endpoint;
    enum MHD_Result ret = MHD_queue_response(c, (unsigned)rs->status, resp);
    MHD_destroy_response(resp);
    return ret;
}

/* Answers a request whose body is (or may be) still arriving, and closes:
 * 413 for a body over the limit (declared, or passing it while it arrives),
 * and the 404/405/415/503 refusals of a request that announced a body.
 * libmicrohttpd 0.9.75 queues a response only before the upload starts or
 * after it ends; reading and discarding the rest costs unbounded time, and
 * closing on a client that is still sending makes the kernel send a RST,
 * which loses the response in the client's receive buffer (now and then:
 * often enough for the daemon tests to see it). So the whole
 * response, a few hundred bytes, is written to the socket here, the write
 * side shut, and the connection drained for a moment (a lingering close, as
 * Apache and nginx do: the client stops sending when it sees Connection:
 * close, and its FIN ends the wait, at most 1 s) before MHD closes it. */
static enum MHD_Result answer_and_close(struct http_server *s, struct MHD_Connection *c,
                                        struct req *r, struct handler_response *rs)
{
    /* Over TLS the socket carries records, not bytes: MHD answers (with
     * Connection: close) and closes */
    if (r->srv && r->srv->tls_cert) return respond(r->srv, c, r, rs, true);
    char msg[2048], extra[640] = "";
    if (rs->allow[0]) snprintf(extra, sizeof extra, "Allow: %s\r\n", rs->allow);
    if (rs->www_authenticate[0])
        snprintf(extra + strlen(extra), sizeof extra - strlen(extra), "WWW-Authenticate: %s\r\n",
                 rs->www_authenticate);
    if (rs->retry_after)
        snprintf(extra + strlen(extra), sizeof extra - strlen(extra), "Retry-After: %u\r\n",
                 rs->retry_after);
    handler_cors(&s->env, MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Origin"), rs);
    if (rs->cors_origin[0])
        snprintf(extra + strlen(extra), sizeof extra - strlen(extra),
                 "Access-Control-Allow-Origin: %s\r\nAccess-Control-Expose-Headers: %s\r\n",
                 rs->cors_origin, HANDLER_CORS_EXPOSE_HEADERS);
    if (rs->cors_vary)
        snprintf(extra + strlen(extra), sizeof extra - strlen(extra), "Vary: Origin\r\n");
    const char *reason = MHD_get_reason_phrase_for((unsigned)rs->status);
    /* a HEAD answer has the GET's headers and no body (RFC 9110 9.3.2) */
    bool head = !strcmp(r->method, "HEAD");
    int n = snprintf(msg, sizeof msg,
                     "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\n%s"
                     "Connection: close\r\n\r\n%.*s",
                     rs->status, reason ? reason : "", rs->content_type, rs->body_len, extra,
                     head ? 0 : (int)rs->body_len, rs->body ? rs->body : "");
    r->answered = true;
    r->status = rs->status;
    r->bytes = rs->body_len;
    handler_response_free(rs);
    const union MHD_ConnectionInfo *ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
    if (!ci || n <= 0 || (size_t)n >= sizeof msg) return MHD_NO;
    int fd = ci->connect_fd;
    size_t off = 0;
    double give_up = now() + 0.5;
    while (off < (size_t)n && now() < give_up) {
        ssize_t w = send(fd, msg + off, (size_t)n - off, MSG_NOSIGNAL);
        if (w > 0) {
            off += (size_t)w;
        } else if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
            struct pollfd p = {fd, POLLOUT, 0};
            poll(&p, 1, 50);
        } else {
            return MHD_NO;
        }
    }
    shutdown(fd, SHUT_WR);
    char sink[16384];
    double until = now() + 1.0;
    while (now() < until) {
        struct pollfd p = {fd, POLLIN, 0};
        int pr = poll(&p, 1, 50);
        if (pr < 0 && errno != EINTR) break;
        if (pr <= 0) continue;
        ssize_t got = recv(fd, sink, sizeof sink, 0);
        if (got == 0) break; /* the client closed */
        if (got < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) break;
    }
    return MHD_NO; /* MHD closes the connection */
}

static enum MHD_Result too_large(struct http_server *s, struct MHD_Connection *c, struct req *r)
{
    char detail[128];
    snprintf(detail, sizeof detail, "the body is larger than the limit of %zu bytes",
             s->cfg.limits.max_body);
    struct handler_response rs;
    memset(&rs, 0, sizeof rs);
    handler_error(&rs, 413, detail);
    return answer_and_close(s, c, r, &rs);
}

/* Does the request announce a body (that a refusal leaves unread)? */
static bool has_body(struct MHD_Connection *c)
{
    const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
    return (cl && strcmp(cl, "0")) ||
           MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_TRANSFER_ENCODING);
}

static enum MHD_Result refuse(struct http_server *s, struct MHD_Connection *c, struct req *r,
                              int status, const char *detail)
{
    struct handler_response rs;
    memset(&rs, 0, sizeof rs);
    handler_error(&rs, status, detail);
    rs.endpoint = r->ep;
    if (status == 503 && !rs.retry_after) rs.retry_after = 1;
    /* a refused body is never read: the connection cannot be reused */
    return has_body(c) ? answer_and_close(s, c, r, &rs) : respond(s, c, r, &rs, true);
}

/* MHD_OPTION_URI_LOG_CALLBACK: the first word on a request, as soon as its
 * request line is read and before MHD decodes the URI in place. The request's
 * state starts here, with the raw URI's length (for 414) and a copy of its
 * query (the handler reads `scene` from it). NULL when out of memory:
 * on_request then answers 500. */
static void *on_uri(void *cls, const char *uri, struct MHD_Connection *c)
{
    (void)c;
    struct http_server *s = cls;
    struct req *r = mem_calloc(1, sizeof *r);
    if (!r) return NULL;
    r->t0 = now();
    r->url_len = uri ? strlen(uri) : 0;
    const char *q = uri ? strchr(uri, '?') : NULL;
    if (q && r->url_len <= s->cfg.max_url) {
        size_t n = strcspn(q + 1, "#");
        r->query = mem_alloc(n + 1);
        if (!r->query) {
            mem_free(r);
            return NULL;
        }
        memcpy(r->query, q + 1, n);
        r->query[n] = '\0';
    }
    return r;
}

static enum MHD_Result on_request(void *cls, struct MHD_Connection *c, const char *url,
                                  const char *method, const char *version,
                                  const char *upload_data, size_t *upload_data_size,
                                  void **con_cls)
{
    (void)version;
    struct http_server *s = cls;
    struct req *r = *con_cls;
    if (!r || !r->started) {
        /* phase 1: the headers are in (on_uri made r, or ran out of memory) */
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
        struct conn *cs = ci ? ci->socket_context : NULL;
        if (cs && !cs->used) {
            cs->used = true;
            atomic_fetch_sub(&s->fresh, 1);
        }
        if (!r) {
            /* out of memory: a static 500 (MHD allocates the response itself) */
            *con_cls = &oom_req;
            struct MHD_Response *resp = MHD_create_response_from_buffer(
                sizeof OOM_PROBLEM - 1, (void *)(uintptr_t)OOM_PROBLEM, MHD_RESPMEM_PERSISTENT);
            if (!resp) return MHD_NO;
            MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, "application/problem+json");
            MHD_add_response_header(resp, MHD_HTTP_HEADER_CONNECTION, "close");
            enum MHD_Result ret = MHD_queue_response(c, 500, resp);
            MHD_destroy_response(resp);
            return ret;
        }
        r->started = true;
        r->srv = s;
        r->ep = handler_route(url);
        snprintf(r->method, sizeof r->method, "%s", method);
        snprintf(r->path, sizeof r->path, "%s", url);
        body_init(&r->body, s->cfg.limits.max_body);

        /* the URL's length is known before anything else (and the
         * connection's memory limit lets a URL of max_url reach here) */
        if (r->url_len > s->cfg.max_url) {
            char detail[160];
            snprintf(detail, sizeof detail,
                     "the URL is %zu bytes, longer than this server's limit of %zu: send the "
                     "scene in a POST body",
                     r->url_len, s->cfg.max_url);
            return refuse(s, c, r, 414, detail);
        }

        if (atomic_load(&s->connections) > (int)s->cfg.max_connections)
            return refuse(s, c, r, 503, "too many connections; retry later");

        /* Tokens first, before anything about the path is told: only the
         * probes, the playground page (a browser cannot send a token with a
         * page load) and /metrics with --metrics-public are open. */
        bool open_ep = r->ep == HANDLER_EP_HEALTHZ || r->ep == HANDLER_EP_READYZ ||
                       r->ep == HANDLER_EP_UI ||
                       (r->ep == HANDLER_EP_METRICS && s->cfg.metrics_public);
        if (s->auth && !open_ep) {
            const char *ah = MHD_lookup_connection_value(c, MHD_HEADER_KIND,
                                                         MHD_HTTP_HEADER_AUTHORIZATION);
            if (!auth_check(s->auth, ah)) {
                struct handler_response ur;
                memset(&ur, 0, sizeof ur);
                handler_unauthorized(&ur, ah != NULL);
                ur.endpoint = r->ep;
                return has_body(c) ? answer_and_close(s, c, r, &ur) : respond(s, c, r, &ur, false);
            }
        }

        struct handler_request hrq = {
            method, url, MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_TYPE),
            NULL, 0, r->query, NULL};
        struct handler_response rs;
        if (handler_precheck(&hrq, &rs))
            return has_body(c) ? answer_and_close(s, c, r, &rs) : respond(s, c, r, &rs, false);

        const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND,
                                                     MHD_HTTP_HEADER_CONTENT_LENGTH);
        unsigned long long declared = 0;
        if (cl) {
            errno = 0;
            char *end;
            declared = strtoull(cl, &end, 10);
            if (errno || end == cl || declared > s->cfg.limits.max_body) return too_large(s, c, r);
        }
        /* only the work is bounded: /healthz, /readyz, /metrics and the
         * document are always answered, however busy the server is */
        if (handler_endpoint_heavy(r->ep)) {
            if (atomic_fetch_add(&s->heavy, 1) >= (int)s->cfg.max_inflight) {
                atomic_fetch_sub(&s->heavy, 1);
                return refuse(s, c, r, 503, "the server is busy; retry later");
            }
            r->heavy = true;
            /* The whole declared body in one block (the limit was checked
             * above; only --max-inflight requests get here): growing a
             * large upload by doubling copies it about twice over and
             * faults in every copy. A failed reservation is no error: the body then
             * grows as it arrives, and a failure there is answered. */
            if (declared > 0) (void)body_reserve(&r->body, (size_t)declared, NULL);
        }
        atomic_fetch_add(&s->inflight, 1);
        r->inflight = true;
        metrics_inflight_add(1);
        return MHD_YES;
    }
    if (r == &oom_req) {
        *upload_data_size = 0;
        return MHD_YES;
    }
    if (*upload_data_size) {
        /* phase 2: a piece of the body */
        size_t n = *upload_data_size;
        *upload_data_size = 0;
        if (r->answered) return MHD_YES;
        switch (body_append(&r->body, upload_data, n)) {
        case BODY_OK:
            return MHD_YES;
        case BODY_TOO_LARGE:
            body_free(&r->body);
            return too_large(s, c, r);
        case BODY_NOMEM:
        default:
            body_free(&r->body);
            return refuse(s, c, r, 500, "out of memory while reading the body");
        }
    }
    /* phase 3: the whole body is in */
    if (r->answered) return MHD_YES;
    struct handler_env env = s->env;
    env.draining = atomic_load(&s->draining);
    /* another render or intensities request is in flight: the cores are
     * already shared, and a second thread per request would only add its
     * start-up and the contention (the throughput with 4 connections is in
     * bench/RESULTS.md, `make bench`) */
    if (atomic_load(&s->heavy) > 1) env.threads = 1;
    struct handler_request hrq = {
        method, url, MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_TYPE),
        r->body.data, r->body.len, r->query,
        MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_IF_NONE_MATCH)};
    /* A render or intensities request is watched while it is worked on: the
     * watchdog sets its flag at the deadline (counted from the headers) or
     * when the client closes the connection, and the core stops. */
    bool watched = false;
    env.deadline = s->cfg.deadline;
    if (r->heavy) {
        double deadline = s->cfg.deadline ? r->t0 + s->cfg.deadline : 0;
        if (deadline > 0 && now() >= deadline) {
            env.cancel = &expired;
        } else {
            const union MHD_ConnectionInfo *ci =
                MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
            watchdog_add(s->wd, &r->wde, ci ? ci->connect_fd : -1, deadline);
            env.cancel = &r->wde.flag;
            watched = true;
        }
    }
    struct handler_response rs;
    handler_handle(&env, &hrq, &rs);
    int why = watched ? watchdog_remove(s->wd, &r->wde) : env.cancel ? WATCHDOG_DEADLINE : 0;
    body_free(&r->body);
    if (rs.cancelled && why == WATCHDOG_GONE) {
        /* nobody to answer: close, and log it as nginx does (499) */
        metrics_client_gone();
        handler_response_free(&rs);
        r->answered = true;
        r->status = 499;
        r->ep = rs.endpoint;
        return MHD_NO;
    }
    if (rs.cancelled) metrics_deadline_exceeded();
    return respond(s, c, r, &rs, false);
}

static void access_log(const struct http_server *s, const struct req *r, double dt)
{
    if (s->cfg.quiet) return;
    char line[512];
    char st[8];
    if (r->status) snprintf(st, sizeof st, "%d", r->status);
    else snprintf(st, sizeof st, "-");
    int n = snprintf(line, sizeof line, "phongd: %s %s %s %zu %.3fms\n", r->method, r->path, st,
                     r->bytes, dt * 1e3);
    if (n > 0) {
        if ((size_t)n >= sizeof line) n = (int)sizeof line - 1;
        /* one write(2) per line so that lines from several threads never interleave */
        ssize_t w = write(STDERR_FILENO, line, (size_t)n);
        (void)w;
    }
}

static void on_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    (void)c;
    (void)toe;
    struct http_server *s = cls;
    struct req *r = *con_cls;
    if (!r) return;
    *con_cls = NULL;
    if (r == &oom_req) return;
    if (!r->started) {
        /* on_uri made it, then MHD itself ended the request (headers too
         * large, a client gone): nothing was counted, nothing to log */
        mem_free(r->query);
        mem_free(r);
        return;
    }
    double dt = now() - r->t0;
    if (r->status) {
        metrics_request((int)r->ep, r->status, dt);
        if (r->pixels) metrics_pixels(r->pixels);
    }
    access_log(s, r, dt);
    if (r->heavy) atomic_fetch_sub(&s->heavy, 1);
    if (r->inflight) {
        atomic_fetch_sub(&s->inflight, 1);
        metrics_inflight_add(-1);
    }
    body_free(&r->body);
    mem_free(r->query);
    mem_free(r);
}

static void on_connection(void *cls, struct MHD_Connection *c, void **socket_context,
                          enum MHD_ConnectionNotificationCode toe)
{
    (void)c;
    struct http_server *s = cls;
    if (toe == MHD_CONNECTION_NOTIFY_STARTED) {
        atomic_fetch_add(&s->connections, 1);
        struct conn *cs = mem_calloc(1, sizeof *cs);
        if (cs) atomic_fetch_add(&s->fresh, 1);
        *socket_context = cs;
    } else if (toe == MHD_CONNECTION_NOTIFY_CLOSED) {
        atomic_fetch_sub(&s->connections, 1);
        struct conn *cs = *socket_context;
        if (cs && !cs->used) atomic_fetch_sub(&s->fresh, 1);
        mem_free(cs);
        *socket_context = NULL;
    }
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    const struct http_server *s = cls;
    if (s->cfg.quiet) return;
    char line[512];
    int n = vsnprintf(line, sizeof line, fmt, ap);
    if (n <= 0) return;
    /* answer_and_close() closes that way on purpose */
    if (!strncmp(line, "Application reported internal error", 35)) return;
    ssize_t w = write(STDERR_FILENO, "phongd: mhd: ", 13);
    w = write(STDERR_FILENO, line, (size_t)n < sizeof line ? (size_t)n : sizeof line - 1);
    (void)w;
}

/* The whole of a PEM file, NUL-terminated (MHD and GnuTLS take strings). */
static char *read_pem(const char *opt, const char *path, size_t *len, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s %s: %s", opt, path, strerror(errno));
        return NULL;
    }
    size_t cap = 1 << 20, n = 0; /* a certificate chain or key is a few KiB */
    char *b = mem_alloc(cap + 1);
    if (b) n = fread(b, 1, cap + 1, f);
    int bad = !b || ferror(f) || n > cap || n == 0;
    fclose(f);
    if (bad) {
        snprintf(err, errlen, "%s %s: %s", opt, path,
                 !b ? "out of memory" : n == 0 ? "the file is empty" : n > cap ? "larger than 1 MiB" : "read error");
        mem_free(b);
        return NULL;
    }
    b[n] = '\0';
    *len = n;
    return b;
}

/* Reads --tls-cert and --tls-key and checks with GnuTLS (MHD's own TLS
 * library) that they are PEM, and that the key is the certificate's, so
 * that a bad pair is one clear line at start-up and not a failure at the
 * first handshake. Returns 0, or -1 with err. */
static int tls_load(struct http_server *s, const struct config *cfg, char *err, size_t errlen)
{
    if (!cfg->tls_cert || !cfg->tls_key) {
        snprintf(err, errlen, "--tls-cert and --tls-key go together: %s is missing",
                 cfg->tls_cert ? "--tls-key" : "--tls-cert");
        return -1;
    }
    if (MHD_is_feature_supported(MHD_FEATURE_TLS) != MHD_YES) {
        snprintf(err, errlen, "--tls-cert: this libmicrohttpd is built without TLS");
        return -1;
    }
    size_t clen = 0;
    s->tls_cert = read_pem("--tls-cert", cfg->tls_cert, &clen, err, errlen);
    if (!s->tls_cert) return -1;
    s->tls_key = read_pem("--tls-key", cfg->tls_key, &s->tls_key_len, err, errlen);
    if (!s->tls_key) return -1;
    gnutls_certificate_credentials_t cr;
    if (gnutls_certificate_allocate_credentials(&cr) < 0) {
        snprintf(err, errlen, "--tls-cert: out of memory");
        return -1;
    }
    gnutls_datum_t cd = {(unsigned char *)s->tls_cert, (unsigned)clen};
    gnutls_datum_t kd = {(unsigned char *)s->tls_key, (unsigned)s->tls_key_len};
    int rc = gnutls_certificate_set_x509_key_mem(cr, &cd, &kd, GNUTLS_X509_FMT_PEM);
    gnutls_certificate_free_credentials(cr);
    if (rc < 0) {
        snprintf(err, errlen, "--tls-cert %s --tls-key %s: not a usable PEM certificate and key: %s",
                 cfg->tls_cert, cfg->tls_key, gnutls_strerror(rc));
        return -1;
    }
    return 0;
}

static void tls_free(struct http_server *s)
{
    if (s->tls_key) memset(s->tls_key, 0, s->tls_key_len);
    mem_free(s->tls_key);
    mem_free(s->tls_cert);
    s->tls_key = s->tls_cert = NULL;
}

/* Enough descriptors for the connection limit, if the hard limit allows. */
static unsigned fit_fd_limit(unsigned want)
{
    struct rlimit rl;
    if (getrlimit(RLIMIT_NOFILE, &rl) != 0) return want;
    rlim_t need = (rlim_t)want + 64;
    if (rl.rlim_cur < need) {
        rl.rlim_cur = rl.rlim_max == RLIM_INFINITY || rl.rlim_max >= need ? need : rl.rlim_max;
        setrlimit(RLIMIT_NOFILE, &rl);
        getrlimit(RLIMIT_NOFILE, &rl);
    }
    if (rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < need)
        return rl.rlim_cur > 128 ? (unsigned)(rl.rlim_cur - 64) : 64;
    return want;
}

/* A connection's memory (MHD_OPTION_CONNECTION_MEMORY_LIMIT): MHD reads the
 * request line and the headers into it and answers 414 or 431 itself when
 * they do not fit, so it must hold a URL of max_url and still leave the
 * headers the room MHD's default of 32 KiB gives them. */
static size_t conn_memory(size_t max_url)
{
    const size_t mhd_default = 32u * 1024u;
    return max_url + mhd_default;
}

struct http_server *http_start(const struct config *cfg, char *err, size_t errlen)
{
    struct http_server *s = mem_calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    s->cfg = *cfg;
    if (cfg->auth_token_file) {
        s->auth = auth_load(cfg->auth_token_file, err, errlen);
        if (!s->auth) {
            mem_free(s);
            errno = EINVAL;
            return NULL;
        }
    }
    if ((cfg->tls_cert || cfg->tls_key) && tls_load(s, cfg, err, errlen) != 0) {
        tls_free(s);
        auth_free(s->auth);
        mem_free(s);
        errno = EINVAL;
        return NULL;
    }
    s->wd = watchdog_start(err, errlen);
    if (!s->wd) {
        tls_free(s);
        auth_free(s->auth);
        mem_free(s);
        return NULL;
    }
    /* Freed request buffers stay in the heap for the next request
     * (mem_keep_freed); after --release-idle seconds with none in hand they
     * go back to the kernel, as a malloc with a decay time would do. */
    if (cfg->release_idle) watchdog_on_idle(s->wd, cfg->release_idle, release_memory, NULL);
    s->env = handler_env_default();
    s->env.limits = cfg->limits;
    s->env.threads = cfg->threads ? cfg->threads : 1;
    /* The render and PNG workers, made once: a lone request is split over
     * them and the thread that took it; under load each request keeps to
     * its own thread (on_request). A pool that cannot be made leaves the
     * core to start threads of its own. */
    if (s->env.threads > 1) s->pool = pool_create(s->env.threads - 1);
    s->env.pool = s->pool;
    s->cache = cache_create(cfg->cache_bytes);
    if (cfg->cache_bytes && !s->cache) {
        snprintf(err, errlen, "out of memory");
        pool_destroy(s->pool);
        mem_free(s);
        return NULL;
    }
    s->env.cache = s->cache;
    s->env.cors_origins = s->cfg.cors_origins;
    atomic_init(&s->draining, false);
    atomic_init(&s->inflight, 0);
    atomic_init(&s->heavy, 0);
    atomic_init(&s->connections, 0);
    atomic_init(&s->fresh, 0);

    struct sockaddr_in sin;
    struct sockaddr_in6 sin6;
    struct sockaddr *sa;
    unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_ITC;
    if (!cfg->quiet) flags |= MHD_USE_ERROR_LOG;
    memset(&sin, 0, sizeof sin);
    memset(&sin6, 0, sizeof sin6);
    if (inet_pton(AF_INET, cfg->bind, &sin.sin_addr) == 1) {
        sin.sin_family = AF_INET;
        sin.sin_port = htons((uint16_t)cfg->port);
        sa = (struct sockaddr *)&sin;
    } else if (inet_pton(AF_INET6, cfg->bind, &sin6.sin6_addr) == 1) {
        sin6.sin6_family = AF_INET6;
        sin6.sin6_port = htons((uint16_t)cfg->port);
        sa = (struct sockaddr *)&sin6;
        flags |= MHD_USE_IPv6;
    } else {
        snprintf(err, errlen, "--bind %s is not an IPv4 or IPv6 address", cfg->bind);
        pool_destroy(s->pool);
        cache_destroy(s->cache);
        watchdog_stop(s->wd);
        tls_free(s);
        auth_free(s->auth);
        mem_free(s);
        errno = EINVAL;
        return NULL;
    }
    /* MHD's own hard limit sits above ours, so that the connections between
     * the two get a fast 503 from on_request() instead of a reset or a hang */
    unsigned slack = cfg->max_connections / 4 > 16 ? cfg->max_connections / 4 : 16;
    unsigned hard = fit_fd_limit(cfg->max_connections + slack);
    unsigned threads = cfg->threads ? cfg->threads : 1;
    /* HTTPS through MHD's own GnuTLS: the options only when asked for */
    struct MHD_OptionItem tls_opts[3] = {{MHD_OPTION_END, 0, NULL}};
    if (s->tls_cert) {
        flags |= MHD_USE_TLS;
        tls_opts[0] = (struct MHD_OptionItem){MHD_OPTION_HTTPS_MEM_KEY, 0, s->tls_key};
        tls_opts[1] = (struct MHD_OptionItem){MHD_OPTION_HTTPS_MEM_CERT, 0, s->tls_cert};
        tls_opts[2] = (struct MHD_OptionItem){MHD_OPTION_END, 0, NULL};
    }
    s->d = MHD_start_daemon(
        flags, (uint16_t)cfg->port, NULL, NULL, &on_request, s, MHD_OPTION_EXTERNAL_LOGGER,
        &mhd_log, s, MHD_OPTION_SOCK_ADDR, sa,
        MHD_OPTION_THREAD_POOL_SIZE, (unsigned int)(threads > 1 ? threads : 0),
        MHD_OPTION_CONNECTION_LIMIT, (unsigned int)hard, MHD_OPTION_CONNECTION_TIMEOUT,
        (unsigned int)cfg->timeout, MHD_OPTION_NOTIFY_COMPLETED, &on_completed, s,
        MHD_OPTION_NOTIFY_CONNECTION, &on_connection, s, MHD_OPTION_LISTEN_BACKLOG_SIZE, (unsigned int)1024,
        MHD_OPTION_URI_LOG_CALLBACK, &on_uri, s,
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, conn_memory(cfg->max_url), MHD_OPTION_ARRAY, tls_opts,
        MHD_OPTION_END);
    if (!s->d) {
        snprintf(err, errlen, "cannot listen on %s port %u: %s", cfg->bind, cfg->port,
                 strerror(errno));
        pool_destroy(s->pool);
        cache_destroy(s->cache);
        watchdog_stop(s->wd);
        tls_free(s);
        auth_free(s->auth);
        mem_free(s);
        return NULL;
    }
    const union MHD_DaemonInfo *di = MHD_get_daemon_info(s->d, MHD_DAEMON_INFO_BIND_PORT);
    s->port = di ? di->port : cfg->port;
    return s;
}

unsigned http_port(const struct http_server *s) { return s->port; }

static void nap(long ms)
{
    struct timespec t = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&t, NULL);
}

/* Is a connection waiting in the listening socket's backlog? */
static bool backlog_pending(struct http_server *s)
{
    const union MHD_DaemonInfo *di = MHD_get_daemon_info(s->d, MHD_DAEMON_INFO_LISTEN_FD);
    if (!di || di->listen_fd == MHD_INVALID_SOCKET) return false;
    struct pollfd p = {di->listen_fd, POLLIN, 0};
    return poll(&p, 1, 0) > 0 && (p.revents & POLLIN);
}

/* How long after SIGTERM connections already in the listen backlog are still
 * taken in (they were made before the signal, most likely). */
#define DRAIN_BACKLOG_SECONDS 1.0

void http_drain(struct http_server *s, unsigned max_seconds)
{
    if (!s || s->quiesced) return;
    atomic_store(&s->draining, true);
    double start = now(), end = start + max_seconds;
    /* 1. take what already waits in the backlog: those clients connected
     * before the signal. The backlog empties as soon as a pool thread is
     * free to accept. Bounded by DRAIN_BACKLOG_SECONDS, not by the backlog
     * running dry: clients that keep reconnecting would otherwise keep the
     * daemon accepting long after the signal. The window counts only time
     * when a server thread is free to accept: while every one of them is
     * busy with a request (a long render), the connections that wait were
     * made before the signal and would be reset if the socket closed now;
     * the whole drain stays bounded by max_seconds. */
    double window = max_seconds / 2.0 < DRAIN_BACKLOG_SECONDS ? max_seconds / 2.0
                                                               : DRAIN_BACKLOG_SECONDS;
    int server_threads = s->cfg.threads > 1 ? (int)s->cfg.threads : 1;
    double backlog_end = start + window, last = start;
    int quiet = 0;
    while (quiet < 3 && now() < end - 0.5) {
        double t = now();
        if (atomic_load(&s->inflight) >= server_threads) backlog_end += t - last; /* no one can accept */
        last = t;
        if (t >= backlog_end) break;
        quiet = backlog_pending(s) ? 0 : quiet + 1;
        nap(10);
    }
    /* 2. accept no more, and close the listening socket at once, so that a
     * late client (or a load balancer) is refused and tries elsewhere rather
     * than being queued and reset at exit. */
    s->quiesced_fd = MHD_quiesce_daemon(s->d);
    s->quiesced = true;
    if (s->quiesced_fd != MHD_INVALID_SOCKET) {
        close(s->quiesced_fd);
        s->quiesced_fd = MHD_INVALID_SOCKET;
    }
    /* 3. finish what is in flight. Connections accepted but still waiting
     * behind a busy thread for their headers to be read ("fresh") become in
     * flight as soon as that thread is free; one that sends nothing is given
     * up on 1 s after the last request finished. */
    double idle_since = -1;
    while (now() < end) {
        int inflight = atomic_load(&s->inflight), fresh = atomic_load(&s->fresh);
        if (inflight > 0) {
            idle_since = -1;
        } else {
            if (idle_since < 0) idle_since = now();
            double idle = now() - idle_since;
            if ((fresh == 0 && idle >= 0.02) || idle > 1.0) break;
        }
        nap(5);
    }
    /* let the last responses leave the socket buffers */
    nap(20);
}

void http_stop(struct http_server *s)
{
    if (!s) return;
    if (s->d) MHD_stop_daemon(s->d);
    pool_destroy(s->pool);
    if (s->quiesced && s->quiesced_fd != MHD_INVALID_SOCKET) close(s->quiesced_fd);
    cache_destroy(s->cache);
    watchdog_stop(s->wd);
    tls_free(s);
    auth_free(s->auth);
    mem_free(s);
}

int http_reload(struct http_server *s, char *err, size_t errlen)
{
    if (!s->auth) return 0;
    return auth_reload(s->auth, err, errlen);
}
