/* http.c -- the libmicrohttpd side of the daemon (see http.h): everything
 * about a request that needs the socket or the server's state, and so the
 * refusals decided before a request reaches handler.c: the token (401), the
 * body and URL limits (413, 414), --max-connections and --max-inflight (503),
 * the deadline and the client gone (the watchdog). What to answer a request
 * that gets through is handler.c's. */
#include "service/http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <float.h>
#include <fcntl.h>
#include <gnutls/gnutls.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "util/alloc.h"
#include "util/body.h"
#include "util/pool.h"
#include "output/pipeline.h"
#include "service/cache.h"
#include "service/handler.h"
#include "service/metrics.h"
#include "service/watchdog.h"
#include "service/auth.h"
#include "service/jobs.h"
#include "service/netguard.h"

struct http_server {
    struct MHD_Daemon *d;
    struct config cfg;
    struct handler_env env;   /* the template; draining is read from below */
    unsigned port;
    atomic_bool draining;
    atomic_int inflight;      /* requests past their headers, not yet completed */
    atomic_int heavy;         /* compute slots taken: bounded by --max-inflight */
    atomic_int connections;   /* open connections */
    atomic_int fresh;         /* connections that have not yet sent a request */
    atomic_size_t body_bytes; /* request bodies held (charged), bounded by body_limit */
    size_t body_limit;        /* --max-body-memory */
    atomic_size_t answer_bytes; /* answers sent by blocks, made and not yet freed, and
                                   the streams' memory (pipeline and queue) */
    pthread_mutex_t stop_mu;  /* stopping and the submission of a stream's next blocks */
    bool stopping;            /* http_stop has begun: a stream takes no more compute */
    struct pool *pool;        /* render and PNG workers one request may split over (or NULL) */
    struct jobs *jobs;        /* the compute threads: complete heavy requests run there */
    struct netguard *guard;   /* header timeouts, --min-rate, lingering closes */
    struct auth_limiter *limiter; /* repeated 401s per address (NULL: no limit) */
    MHD_socket quiesced_fd;   /* the listening socket after MHD_quiesce_daemon */
    bool quiesced;
    struct cache *cache;      /* the response cache, NULL when --cache-bytes 0 */
    struct watchdog *wd;      /* deadlines and clients gone, of the heavy requests */
    struct auth *auth;        /* the tokens of --auth-token-file, NULL = open */
    char *tls_cert, *tls_key; /* PEM, NUL-terminated, while the daemon runs (HTTPS) */
    size_t tls_key_len;
};

/* A connection's state, MHD's socket context (MHD_OPTION_NOTIFY_CONNECTION). */
struct conn {
    bool used;                /* has sent a request; until then it counts in server->fresh */
    struct netguard_conn g;   /* what the guard watches */
};

/* The state of one request, MHD's *con_cls. */
struct stream;

struct req {
    struct body body;
    double t0;      /* the request line was read: the deadline counts from here */
    bool inflight;  /* counted in server->inflight */
    bool heavy;     /* holds a compute slot (server->heavy) */
    size_t charged; /* bytes of server->body_bytes this request holds */
    bool answered;  /* a response is queued: ignore further upload data */
    int status;     /* of the queued response, 0 = none */
    const char *unsent; /* why that response was never sent (the access log), or NULL */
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
    struct conn *cs;           /* its connection's state (NULL if that could not be made) */
    char client[64];           /* the peer's address, for the log */
    /* handed to a compute thread: */
    struct MHD_Connection *c;
    struct jobs_item job;
    struct handler_env jenv;
    struct handler_request jrq;
    struct handler_response jrs;
    bool watched;
    int why;                   /* the watchdog's verdict */
    atomic_bool done;          /* jrs is the answer: the connection was resumed for it */
    struct stream *st;         /* a streamed answer's state, until the response owns it */
};

/* watchdog_on_idle's callback: the daemon has been idle a while. */
static void release_memory(void *arg)
{
    (void)arg;
    mem_release_idle();
}

/* The flag of a request whose deadline passed before its work began. */
static atomic_int expired = 1;

/* The state of a request whose own state could not be allocated: it is
 * answered with a static 500 and ignored from then on. */
static struct req oom_req;
static const char OOM_PROBLEM[] =
    "{\"type\":\"urn:phongd:problem:internal\",\"title\":\"Internal server error\","
    "\"status\":500,\"detail\":\"out of memory\",\"pointer\":\"\"}";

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

/* Answers larger than this are handed to MHD a block at a time (a reader
 * callback), so that each block handed to the socket counts for --min-rate
 * and a client that stops reading is seen stopping. */
#define HTTP_SEND_BLOCK ((size_t)64 * 1024)

/* A body sent by blocks: the buffer, and the connection whose rate it feeds. */
struct sendbuf {
    char *data;
    size_t len;
    struct netguard_conn *g; /* NULL: not counted */
    atomic_size_t *held;     /* the server's answer_bytes, which holds len */
};

static ssize_t send_block(void *cls, uint64_t pos, char *buf, size_t max)
{
    struct sendbuf *sb = cls;
    if (pos >= sb->len) return MHD_CONTENT_READER_END_OF_STREAM;
    size_t n = sb->len - (size_t)pos < max ? sb->len - (size_t)pos : max;
    memcpy(buf, sb->data + pos, n);
    if (sb->g) netguard_bytes(sb->g, n);
    return (ssize_t)n;
}

static void send_free(void *cls)
{
    struct sendbuf *sb = cls;
    atomic_fetch_sub(sb->held, sb->len);
    mem_free(sb->data);
    mem_free(sb);
}

/* ---- streamed answers ------------------------------------------------------
 *
 * A large intensities answer (a POST body of HTTP_STREAM_MIN_BODY and more,
 * HTTP/1.1), or a PNG or EXR whose compressed file is over its share of
 * --max-answer-memory (http_streamable; its first pass is the handler's,
 * handler.h stream_keep, and its length is known), is not made whole: the compute thread that shades it pulls its
 * first HTTP_STREAM_QUEUE blocks from the pipeline (output/pipeline.h) into
 * the stream's queue, gives its compute slot back and resumes the
 * connection; the I/O thread sends the headers (chunked) and then the
 * blocks, from stream_read, MHD's content reader. When the queue is down to
 * half, the next blocks are asked for as a job on a compute thread
 * (stream_fill), which fills the queue and returns: no thread waits for a
 * slow client, and a client slower than the producer leaves the producer
 * idle with a full queue. When the queue is empty the connection is
 * suspended until the producer resumes it (the guard counts that time as
 * the server's, NETGUARD_WORK, not the client's). The compute slot is held
 * only for the first blocks (the shading); the later blocks are printing
 * paced by the client, on the compute threads but outside --max-inflight,
 * and a client too slow for --min-rate is closed by the guard, which frees
 * the stream (its producer, if printing, stops at its next piece).
 *
 * Ownership: the request (r->st) until the response is queued, then the
 * MHD response (stream_gone when MHD destroys it); a fill job in flight
 * (producing) keeps it alive after that, and the last of the two frees it.
 */
#define HTTP_STREAM_QUEUE 4u
#define HTTP_STREAM_MIN_BODY ((size_t)256 * 1024)

/* Whether the answer to this request may be streamed: a large intensities
 * POST over HTTP/1.1 (chunked: HTTP/1.0 has no chunks to tell a cut answer
 * by), or a render's GET or POST, whose PNG or EXR is streamed only when its
 * compressed file is over its share of --max-answer-memory (handler.h,
 * stream_keep), with its length known, so over HTTP/1.0 too. Not a HEAD:
 * it needs no body, and is made whole as before. */
static bool http_streamable(enum handler_endpoint ep, const char *method, const char *version,
                            size_t body_len)
{
    bool v11 = version && !strcmp(version, MHD_HTTP_VERSION_1_1);
    if (ep == HANDLER_EP_INTENSITIES)
        return !strcmp(method, "POST") && body_len >= HTTP_STREAM_MIN_BODY && v11;
    return ep == HANDLER_EP_RENDER && (!strcmp(method, "GET") || !strcmp(method, "POST")) && version;
}

struct stream {
    pthread_mutex_t mu;
    struct http_server *s;
    struct MHD_Connection *c;
    struct netguard_conn *g;   /* NULL: not counted */
    struct req *r;             /* its bytes for the log: valid while MHD reads the stream */
    struct watchdog_entry wde; /* the deadline while the first blocks are made; later the
                                  flag that stops a producer whose client is gone */
    struct handler_response rs; /* the 200 with its pipeline (rs.stream) */
    struct pipeline_block q[HTTP_STREAM_QUEUE];
    unsigned head, count;
    size_t off;                /* bytes of q[head] already handed to MHD */
    bool producing;            /* a fill is queued or running (it alone calls pipeline_next) */
    bool ended;                /* the pipeline has said DONE or failed: end */
    enum pipeline_result end;
    bool waiting;              /* the reader found the queue empty and suspended c */
    bool gone;                 /* MHD destroyed the response */
    bool paused;               /* the guard was told NETGUARD_WORK while c waits */
    size_t held;               /* charged to s->answer_bytes */
    struct jobs_item job;
};

static struct stream *stream_new(struct http_server *s, struct MHD_Connection *c, struct req *r)
{
    struct stream *st = mem_calloc(1, sizeof *st);
    if (!st) return NULL;
    if (pthread_mutex_init(&st->mu, NULL) != 0) {
        mem_free(st);
        return NULL;
    }
    st->s = s;
    st->c = c;
    st->r = r;
    st->g = r->cs && r->cs->g.fd >= 0 ? &r->cs->g : NULL;
    atomic_init(&st->wde.flag, 0);
    return st;
}

static void stream_destroy(struct stream *st)
{
    if (!st) return;
    for (unsigned i = 0; i < st->count; i++)
        mem_free(st->q[(st->head + i) % HTTP_STREAM_QUEUE].data);
    handler_response_free(&st->rs);
    if (st->held) atomic_fetch_sub(&st->s->answer_bytes, st->held);
    pthread_mutex_destroy(&st->mu);
    mem_free(st);
}

/* Pulls blocks until the queue is full, the answer ends or the client is
 * gone; the caller has set producing. Resumes a connection that waits for
 * a block as soon as one is there. Frees st if its response went meanwhile. */
static void stream_fill(struct stream *st)
{
    for (;;) {
        pthread_mutex_lock(&st->mu);
        if (st->gone || st->ended || st->count >= HTTP_STREAM_QUEUE) break;
        pthread_mutex_unlock(&st->mu);
        struct pipeline_block b;
        enum pipeline_result pr = pipeline_next(st->rs.stream, &b);
        pthread_mutex_lock(&st->mu);
        if (pr == PIPELINE_BLOCK && !st->gone) {
            st->q[(st->head + st->count) % HTTP_STREAM_QUEUE] = b;
            st->count++;
        } else if (pr == PIPELINE_BLOCK) {
            mem_free(b.data);
        } else {
            st->ended = true;
            st->end = pr;
        }
        bool wake = st->waiting;
        st->waiting = false;
        pthread_mutex_unlock(&st->mu);
        /* waiting is set only while c is suspended, and c cannot close then */
        if (wake) MHD_resume_connection(st->c);
    }
    st->producing = false;
    bool last = st->gone;
    pthread_mutex_unlock(&st->mu);
    if (last) stream_destroy(st);
}

static void stream_job(void *arg) { stream_fill(arg); }

/* Asks a compute thread for the next blocks (st->producing already set);
 * false once the server is stopping. */
static bool stream_submit(struct stream *st)
{
    struct http_server *s = st->s;
    pthread_mutex_lock(&s->stop_mu);
    bool ok = !s->stopping;
    if (ok) {
        st->job.run = stream_job;
        st->job.arg = st;
        jobs_submit(s->jobs, &st->job);
    }
    pthread_mutex_unlock(&s->stop_mu);
    return ok;
}

/* MHD's content reader, on the I/O thread: the next bytes of the queue. */
static ssize_t stream_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)pos;
    struct stream *st = cls;
    pthread_mutex_lock(&st->mu);
    if (st->count == 0) {
        if (st->ended) {
            /* a failure after the first byte: no final chunk, the client sees
             * the transfer cut (never a partial answer passed off as whole) */
            ssize_t e = st->end == PIPELINE_DONE ? MHD_CONTENT_READER_END_OF_STREAM
                                                 : MHD_CONTENT_READER_END_WITH_ERROR;
            pthread_mutex_unlock(&st->mu);
            return e;
        }
        if (!st->producing) {
            st->producing = true;
            if (!stream_submit(st)) {
                st->producing = false;
                st->ended = true;
                st->end = PIPELINE_CANCELLED;
                pthread_mutex_unlock(&st->mu);
                return MHD_CONTENT_READER_END_WITH_ERROR;
            }
        }
        /* the producer resumes c with the next block: suspended under the
         * lock, so that the resume cannot come first */
        st->waiting = true;
        bool pause = st->g && !st->paused;
        st->paused = st->paused || pause;
        MHD_suspend_connection(st->c);
        pthread_mutex_unlock(&st->mu);
        if (pause) netguard_phase(st->s->guard, st->g, NETGUARD_WORK);
        return 0;
    }
    struct pipeline_block *b = &st->q[st->head];
    size_t n = b->len - st->off < max ? b->len - st->off : max;
    memcpy(buf, b->data + st->off, n);
    st->off += n;
    if (st->off == b->len) {
        mem_free(b->data);
        *b = (struct pipeline_block){NULL, 0};
        st->head = (st->head + 1) % HTTP_STREAM_QUEUE;
        st->count--;
        st->off = 0;
    }
    bool more = !st->producing && !st->ended && st->count <= HTTP_STREAM_QUEUE / 2;
    if (more) st->producing = true;
    bool resumed = st->paused;
    st->paused = false;
    pthread_mutex_unlock(&st->mu);
    if (more && !stream_submit(st)) {
        pthread_mutex_lock(&st->mu);
        st->producing = false;
        st->ended = true;
        st->end = PIPELINE_CANCELLED;
        pthread_mutex_unlock(&st->mu);
    }
    /* back from waiting for the producer: the client's rate counts again */
    if (resumed && !netguard_phase(st->s->guard, st->g, NETGUARD_SEND))
        return MHD_CONTENT_READER_END_WITH_ERROR;
    if (st->g) netguard_bytes(st->g, n);
    st->r->bytes += n;
    return (ssize_t)n;
}

/* MHD destroyed the response (sent, or the connection closed): a producer
 * still printing is told to stop, and the last owner frees the stream. */
static void stream_gone(void *cls)
{
    struct stream *st = cls;
    pthread_mutex_lock(&st->mu);
    st->gone = true;
    atomic_store(&st->wde.flag, WATCHDOG_GONE);
    bool last = !st->producing;
    pthread_mutex_unlock(&st->mu);
    if (last) stream_destroy(st);
}

/* Cache-Control of an answer when tokens are on: a shared cache must not
 * keep what one token holder was given for the next client (RFC 9111
 * 5.2.2.7); the holder's own browser may (api/CHOICES.md). */
#define HTTP_CACHE_CONTROL_PRIVATE "private, max-age=86400"

/* The headers of rs (and the CORS and cache ones this server adds) on
 * resp. close: add Connection: close (as does draining). */
static void add_headers(struct http_server *s, struct MHD_Connection *c,
                        struct MHD_Response *resp, struct handler_response *rs, bool close)
{
    /* 204 and 304 have no content to type */
    if (rs->status != 204 && rs->status != 304)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, rs->content_type);
    if (rs->allow[0]) MHD_add_response_header(resp, MHD_HTTP_HEADER_ALLOW, rs->allow);
    if (rs->etag[0]) MHD_add_response_header(resp, MHD_HTTP_HEADER_ETAG, rs->etag);
    if (rs->cache_control)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CACHE_CONTROL,
                                s->auth ? HTTP_CACHE_CONTROL_PRIVATE : rs->cache_control);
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
    /* with tokens on, what a client gets depends on its Authorization (a
     * 401 or the answer): a cache must tell the two apart */
    if (rs->cors_vary || s->auth)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_VARY,
                                rs->cors_vary && s->auth ? "Origin, Authorization"
                                : s->auth                ? "Authorization"
                                                         : "Origin");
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
}

/* Queues rs as the response (taking its body) and records what the access
 * log and the metrics need. close: add Connection: close. */
static enum MHD_Result respond(struct http_server *s, struct MHD_Connection *c, struct req *r,
                               struct handler_response *rs, bool close)
{
    struct MHD_Response *resp;
    bool blocks = false;
    if (rs->status == 304) {
        /* no Content-Length: RFC 9110 §8.6 allows one in a 304 only if it is
         * the 200's, which is not known without the render. MHD 0.9.75 writes
         * one for every buffer response, so the 304 is a response of unknown
         * size, whose body MHD never sends (HTTP/1.1 clients see
         * Transfer-Encoding: chunked, which RFC 9112 §6.1 allows on a 304) */
        resp = MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 64, &no_content, NULL, NULL);
    } else if (rs->stream && r->st && &r->st->rs == rs) {
        /* chunked when the length is known only at the end (intensities);
         * a PNG's or EXR's is known once it is compressed */
        size_t total = pipeline_length(rs->stream);
        resp = MHD_create_response_from_callback(total == PIPELINE_LENGTH_UNKNOWN ? MHD_SIZE_UNKNOWN : total,
                                                 HTTP_SEND_BLOCK, &stream_read, r->st, &stream_gone);
        if (!resp) return MHD_NO; /* on_completed frees r->st */
        r->st = NULL;             /* the response's now */
        blocks = true;
    } else if (rs->body_static || rs->body_len == 0) {
        resp = MHD_create_response_from_buffer(
            rs->body_len, rs->body ? rs->body : (char *)(uintptr_t)"", MHD_RESPMEM_PERSISTENT);
    } else if (rs->body_len > HTTP_SEND_BLOCK) {
        struct sendbuf *sb = mem_alloc(sizeof *sb);
        resp = NULL;
        if (sb) {
            sb->data = rs->body;
            sb->len = rs->body_len;
            sb->g = r->cs && r->cs->g.fd >= 0 ? &r->cs->g : NULL;
            sb->held = &s->answer_bytes;
            atomic_fetch_add(&s->answer_bytes, rs->body_len);
            resp = MHD_create_response_from_callback(rs->body_len, HTTP_SEND_BLOCK, &send_block,
                                                     sb, &send_free);
            if (!resp) {
                atomic_fetch_sub(&s->answer_bytes, rs->body_len);
                mem_free(sb);
            }
        }
        blocks = resp != NULL;
    } else {
        resp = MHD_create_response_from_buffer_with_free_callback(rs->body_len, rs->body,
                                                                  &mem_free);
    }
    if (!resp) {
        handler_response_free(rs);
        return MHD_NO;
    }
    if (!rs->stream && !rs->body_static && rs->body_len == 0) handler_response_free(rs);
    /* the response owns the body now (freed by MHD through mem_free) */
    rs->body = NULL;
    rs->body_static = false;
    add_headers(s, c, resp, rs, close);
    r->answered = true;
    r->status = rs->status;
    r->bytes = rs->body_len;
    r->pixels = rs->pixels_shaded;
    if (rs->endpoint != HANDLER_EP_COUNT) r->ep = rs->endpoint;
    /* a body sent by blocks is held to --min-rate; the rest fits the socket's buffers */
    if (r->cs) netguard_phase(s->guard, &r->cs->g, blocks ? NETGUARD_SEND : NETGUARD_WORK);
    enum MHD_Result ret = MHD_queue_response(c, (unsigned)rs->status, resp);
    MHD_destroy_response(resp);
    return ret;
}

/* Does the request announce a body (that a refusal leaves unread)? */
static bool has_body(struct MHD_Connection *c)
{
    const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
    return (cl && strcmp(cl, "0")) ||
           MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_TRANSFER_ENCODING);
}

/* After a refusal queued before the body was read: MHD sends it and closes
 * (it reads no more of the request). A second descriptor of the socket goes
 * to the guard, which drains what the client still sends for a moment, so
 * that the close is not a reset that destroys the refusal in the client's
 * receive buffer. No thread waits for it. */
static void linger_after(struct http_server *s, struct MHD_Connection *c)
{
    const union MHD_ConnectionInfo *ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
    if (!ci) return;
    int fd = fcntl(ci->connect_fd, F_DUPFD_CLOEXEC, 0);
    if (fd >= 0) netguard_linger(s->guard, fd, NULL, 0);
}

/* A refusal while the body is arriving (413 past --max-body without a
 * Content-Length, 503 past --max-body-memory, 500): libmicrohttpd 0.9.75
 * queues a response only before the upload starts or after it ends, so the
 * few hundred bytes are written here, without waiting, and the guard
 * finishes the write, shuts the write side and drains (as linger_after).
 * Over TLS the socket carries records: the connection is closed. */
static enum MHD_Result answer_and_close(struct http_server *s, struct MHD_Connection *c,
                                        struct req *r, struct handler_response *rs)
{
    r->answered = true;
    r->status = rs->status;
    r->bytes = rs->body_len;
    if (s->tls_cert) {
        handler_response_free(rs);
        return MHD_NO;
    }
    char msg[2048], extra[640] = "";
    if (rs->retry_after)
        snprintf(extra, sizeof extra, "Retry-After: %u\r\n", rs->retry_after);
    handler_cors(&s->env, MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Origin"), rs);
    if (rs->cors_origin[0])
        snprintf(extra + strlen(extra), sizeof extra - strlen(extra),
                 "Access-Control-Allow-Origin: %s\r\nAccess-Control-Expose-Headers: %s\r\n",
                 rs->cors_origin, HANDLER_CORS_EXPOSE_HEADERS);
    if (rs->cors_vary)
        snprintf(extra + strlen(extra), sizeof extra - strlen(extra), "Vary: Origin\r\n");
    const char *reason = MHD_get_reason_phrase_for((unsigned)rs->status);
    int n = snprintf(msg, sizeof msg,
                     "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\n%s"
                     "Connection: close\r\n\r\n%.*s",
                     rs->status, reason ? reason : "", rs->content_type, rs->body_len, extra,
                     (int)rs->body_len, rs->body ? rs->body : "");
    handler_response_free(rs);
    const union MHD_ConnectionInfo *ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
    if (!ci || n <= 0 || (size_t)n >= sizeof msg) return MHD_NO;
    int fd = fcntl(ci->connect_fd, F_DUPFD_CLOEXEC, 0);
    if (fd < 0) return MHD_NO;
    /* nothing has been sent on this request yet: the send buffer is empty
     * and takes the whole answer at once, but a partial write is finished
     * by the guard */
    ssize_t w = send(fd, msg, (size_t)n, MSG_NOSIGNAL | MSG_DONTWAIT);
    size_t off = w > 0 ? (size_t)w : 0;
    if (off == (size_t)n) shutdown(fd, SHUT_WR);
    netguard_linger(s->guard, fd, msg + off, (size_t)n - off);
    return MHD_NO; /* MHD closes its descriptor; the guard's keeps the socket */
}

/* A refusal decided from the headers: queued at once. With a body announced
 * the connection closes after it (linger_after), else it stays open unless
 * close. */
static enum MHD_Result refuse_rs(struct http_server *s, struct MHD_Connection *c, struct req *r,
                                 struct handler_response *rs, bool close)
{
    bool body = has_body(c);
    if (rs->status == 503 && !rs->retry_after) rs->retry_after = 1;
    enum MHD_Result ret = respond(s, c, r, rs, close || body);
    if (ret == MHD_YES && body) linger_after(s, c);
    return ret;
}

static enum MHD_Result refuse(struct http_server *s, struct MHD_Connection *c, struct req *r,
                              int status, const char *detail, bool close)
{
    struct handler_response rs;
    memset(&rs, 0, sizeof rs);
    handler_error(&rs, status, detail);
    rs.endpoint = r->ep;
    return refuse_rs(s, c, r, &rs, close);
}

static enum MHD_Result too_large(struct http_server *s, struct MHD_Connection *c, struct req *r,
                                 bool arriving)
{
    char detail[128];
    snprintf(detail, sizeof detail, "the body is larger than the limit of %zu bytes",
             s->cfg.limits.max_body);
    struct handler_response rs;
    memset(&rs, 0, sizeof rs);
    handler_error(&rs, 413, detail);
    rs.endpoint = r->ep;
    return arriving ? answer_and_close(s, c, r, &rs) : refuse_rs(s, c, r, &rs, true);
}

/* Takes n more bytes of --max-body-memory for r. False when they do not fit. */
static bool charge(struct http_server *s, struct req *r, size_t n)
{
    size_t have = atomic_load(&s->body_bytes);
    do {
        if (have + n > s->body_limit || have + n < have) return false;
    } while (!atomic_compare_exchange_weak(&s->body_bytes, &have, have + n));
    r->charged += n;
    return true;
}

static void uncharge(struct http_server *s, struct req *r)
{
    if (r->charged) atomic_fetch_sub(&s->body_bytes, r->charged);
    r->charged = 0;
}

/* MHD_OPTION_URI_LOG_CALLBACK: the first word on a request, as soon as its
 * request line is read and before MHD decodes the URI in place. The request's
 * state starts here, with the raw URI's length (for 414) and a copy of its
 * query (the handler reads `scene` from it). NULL when out of memory:
 * on_request then answers 500. */
static void *on_uri(void *cls, const char *uri, struct MHD_Connection *c)
{
    struct http_server *s = cls;
    const union MHD_ConnectionInfo *ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    struct conn *cs = ci ? ci->socket_context : NULL;
    /* a kept-alive connection's next request: its headers have header_timeout from now */
    if (cs && cs->used) netguard_phase(s->guard, &cs->g, NETGUARD_HEADERS);
    struct req *r = mem_calloc(1, sizeof *r);
    if (!r) return NULL;
    r->t0 = now();
    r->cs = cs;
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

/* The peer's address as text, for the log and the failure limit. */
static const struct sockaddr *client_addr(struct MHD_Connection *c)
{
    const union MHD_ConnectionInfo *ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    return ci ? ci->client_addr : NULL;
}

static void addr_text(const struct sockaddr *sa, char *out, size_t n)
{
    out[0] = '\0';
    if (!sa) return;
    if (sa->sa_family == AF_INET)
        inet_ntop(AF_INET, &((const struct sockaddr_in *)(const void *)sa)->sin_addr, out, (socklen_t)n);
    else if (sa->sa_family == AF_INET6)
        inet_ntop(AF_INET6, &((const struct sockaddr_in6 *)(const void *)sa)->sin6_addr, out,
                  (socklen_t)n);
}

/* A compute thread: the request's work, then the connection back to the
 * I/O thread with the answer. The compute slot is given back here, as soon
 * as the answer exists; sending it is the I/O thread's. */
static void compute(void *arg)
{
    struct req *r = arg;
    struct http_server *s = r->srv;
    struct stream *st = r->st;
    handler_handle(&r->jenv, &r->jrq, st ? &st->rs : &r->jrs);
    if (st && st->rs.stream) {
        /* the first blocks (the shading, then the first pieces), under the
         * deadline and holding the slot, before any header is sent */
        st->producing = true;
        stream_fill(st); /* cannot free st: no response owns it yet */
    }
    struct watchdog_entry *we = st ? &st->wde : &r->wde;
    r->why = r->watched ? watchdog_remove(s->wd, we) : r->jenv.cancel ? WATCHDOG_DEADLINE : 0;
    if (st && !st->rs.stream) {
        /* not streamed after all (a problem, a 304, a cache hit) */
        r->jrs = st->rs;
        memset(&st->rs, 0, sizeof st->rs);
    } else if (st) {
        /* failed or cancelled before a byte went out: the whole answer's problem */
        bool failed = st->count == 0 && st->ended && st->end != PIPELINE_DONE;
        if (failed || r->why || (r->jenv.cancel && atomic_load(r->jenv.cancel))) {
            handler_stream_failed(&r->jenv, &st->rs, failed ? st->end : PIPELINE_CANCELLED);
            r->jrs = st->rs;
            memset(&st->rs, 0, sizeof st->rs);
        } else {
            /* what the stream holds while its client reads: --max-answer-memory */
            st->held = pipeline_memory(st->rs.stream) +
                       (size_t)HTTP_STREAM_QUEUE * (PIPELINE_BLOCK_BYTES + 4096);
            atomic_fetch_add(&s->answer_bytes, st->held);
            if (st->rs.server_timing[0]) {
                struct pipeline_stats ps;
                pipeline_stats(st->rs.stream, &ps);
                size_t n = strlen(st->rs.server_timing);
                /* the headers go before the rest is made: the time to the
                 * first blocks, not the shading and encoding of the whole */
                snprintf(st->rs.server_timing + n, sizeof st->rs.server_timing - n,
                         ", first;dur=%.3f, path;desc=\"%s\"",
                         (ps.shade_seconds + ps.encode_seconds) * 1e3, phong_path_name(ps.path));
            }
        }
    }
    body_free(&r->body);
    uncharge(s, r);
    atomic_fetch_sub(&s->heavy, 1);
    r->heavy = false;
    struct MHD_Connection *c = r->c;
    atomic_store(&r->done, true);
    /* r belongs to the I/O thread again from here on */
    MHD_resume_connection(c);
}

/* The answer a compute thread made, back on the I/O thread. */
static enum MHD_Result finish(struct http_server *s, struct MHD_Connection *c, struct req *r)
{
    struct handler_response *rs = &r->jrs;
    if (rs->cancelled && r->why == WATCHDOG_STOPPING) {
        /* cut at --drain-timeout: the connection closes unanswered */
        handler_response_free(rs);
        r->answered = true;
        r->status = 503;
        r->unsent = "the server stopped";
        r->ep = rs->endpoint;
        return MHD_NO;
    }
    if (rs->cancelled && r->why == WATCHDOG_GONE) {
        /* nobody to answer: close, and log it as nginx does (499) */
        metrics_client_gone();
        handler_response_free(rs);
        r->answered = true;
        r->status = 499;
        r->ep = rs->endpoint;
        return MHD_NO;
    }
    if (rs->cancelled) metrics_deadline_exceeded();
    if (r->st && r->st->rs.stream) return respond(s, c, r, &r->st->rs, false);
    return respond(s, c, r, rs, false);
}

/* The first request on a connection takes it out of the "fresh" count.
 * False when the guard answered 408 an instant ago: the request is not ours. */
static bool connection_ours(struct http_server *s, struct MHD_Connection *c)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    struct conn *cs = ci ? ci->socket_context : NULL;
    if (cs && !cs->used) {
        cs->used = true;
        atomic_fetch_sub(&s->fresh, 1);
    }
    return !cs || netguard_phase(s->guard, &cs->g, NETGUARD_BODY);
}

/* on_uri ran out of memory: a static 500 (MHD allocates the response itself) */
static enum MHD_Result answer_oom(struct MHD_Connection *c, void **con_cls)
{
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

/* True when the request may go on past the token check. Otherwise *out is
 * the answer: 429 while its address is throttled, 401 for a missing or
 * wrong token (which counts against the address). */
static bool token_passes(struct http_server *s, struct MHD_Connection *c, struct req *r,
                         const struct sockaddr *peer, struct handler_response *out)
{
    double t = now();
    memset(out, 0, sizeof *out);
    if (auth_limited(s->limiter, peer, t)) {
        metrics_auth_throttled();
        handler_error(out, 429,
                      "too many requests without a valid token from this address; retry later");
        out->endpoint = r->ep;
        double left = auth_retry_after(s->limiter, peer, t);
        out->retry_after = left > 1 ? (unsigned)(left + 0.999) : 1;
        return false;
    }
    const char *ah =
        MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_AUTHORIZATION);
    if (auth_check(s->auth, ah)) return true;
    auth_failed(s->limiter, peer, t);
    handler_unauthorized(out, ah != NULL);
    out->endpoint = r->ep;
    return false;
}

/* Decides from the headers whether the body may be read: only a POST has
 * one, and a declared length must be within --max-body and fit in
 * --max-body-memory. True when it may; otherwise *ret is the answer. */
static bool body_admitted(struct http_server *s, struct MHD_Connection *c, struct req *r,
                          const char *method, enum MHD_Result *ret)
{
    /* every request but a POST that announces a body is refused before a
     * byte of it is read, so a body sent to an open endpoint costs no memory */
    bool post = !strcmp(method, "POST");
    if (!post && has_body(c)) {
        struct handler_response nb;
        memset(&nb, 0, sizeof nb);
        handler_error(&nb, 413, "this request takes no body");
        nb.endpoint = r->ep;
        *ret = refuse_rs(s, c, r, &nb, true);
        return false;
    }
    const char *cl = MHD_lookup_connection_value(c, MHD_HEADER_KIND,
                                                 MHD_HTTP_HEADER_CONTENT_LENGTH);
    unsigned long long declared = 0;
    if (cl) {
        errno = 0;
        char *end;
        declared = strtoull(cl, &end, 10);
        if (errno || end == cl || declared > s->cfg.limits.max_body) {
            *ret = too_large(s, c, r, false);
            return false;
        }
    }
    if (post && declared > 0) {
        /* the declared body is charged to --max-body-memory at once and
         * reserved in one block: growing a large upload by doubling
         * copies it about twice over and faults in every copy */
        if (!charge(s, r, (size_t)declared)) {
            *ret = refuse(s, c, r, 503, "too many request bodies in memory; retry later", true);
            return false;
        }
        (void)body_reserve(&r->body, (size_t)declared, NULL);
    }
    return true;
}

/* Phase 1: the headers are in (on_uri made r, or ran out of memory). Every
 * answer that the headers alone decide is given here. */
static enum MHD_Result on_headers(struct http_server *s, struct MHD_Connection *c, struct req *r,
                                  void **con_cls, const char *url, const char *method)
{
    if (!connection_ours(s, c)) return MHD_NO;
    if (!r) return answer_oom(c, con_cls);
    r->started = true;
    r->srv = s;
    r->ep = handler_route(url);
    snprintf(r->method, sizeof r->method, "%s", method);
    snprintf(r->path, sizeof r->path, "%s", url);
    const struct sockaddr *peer = client_addr(c);
    addr_text(peer, r->client, sizeof r->client);
    body_init(&r->body, s->cfg.limits.max_body);

    /* the URL's length is known before anything else (and the
     * connection's memory limit lets a URL of max_url reach here) */
    if (r->url_len > s->cfg.max_url) {
        char detail[160];
        snprintf(detail, sizeof detail,
                 "the URL is %zu bytes, longer than this server's limit of %zu: send the "
                 "scene in a POST body",
                 r->url_len, s->cfg.max_url);
        return refuse(s, c, r, 414, detail, true);
    }

    bool probe = r->ep == HANDLER_EP_HEALTHZ || r->ep == HANDLER_EP_READYZ;
    /* the probes pass: the connections between --max-connections and
     * MHD's own limit are theirs (and the guard evicts slow headers) */
    if (!probe && atomic_load(&s->connections) > (int)s->cfg.max_connections)
        return refuse(s, c, r, 503, "too many connections; retry later", true);

    /* Tokens first, before anything about the path is told: only the
     * probes, the playground page (a browser cannot send a token with a
     * page load), CORS preflights (a browser never sends one with a
     * token) and /metrics with --metrics-public are open. */
    bool open_ep = probe || r->ep == HANDLER_EP_UI || !strcmp(method, "OPTIONS") ||
                   (r->ep == HANDLER_EP_METRICS && s->cfg.metrics_public);
    struct handler_response rs;
    if (s->auth && !open_ep && !token_passes(s, c, r, peer, &rs))
        return refuse_rs(s, c, r, &rs, false);

    struct handler_request hrq = {
        method, url, MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_TYPE),
        NULL, 0, r->query, NULL};
    if (handler_precheck(&hrq, &rs)) return refuse_rs(s, c, r, &rs, false);

    enum MHD_Result ret;
    if (!body_admitted(s, c, r, method, &ret)) return ret;
    atomic_fetch_add(&s->inflight, 1);
    r->inflight = true;
    metrics_inflight_add(1);
    return MHD_YES;
}

/* The body could not be kept: it is dropped and the request answered
 * status (503 or 500) and closed. */
static enum MHD_Result body_failed(struct http_server *s, struct MHD_Connection *c, struct req *r,
                                   int status, const char *detail)
{
    body_free(&r->body);
    uncharge(s, r);
    struct handler_response rs;
    memset(&rs, 0, sizeof rs);
    handler_error(&rs, status, detail);
    rs.endpoint = r->ep;
    return answer_and_close(s, c, r, &rs);
}

/* Phase 2: a piece of the body, bounded by --max-body and --max-body-memory. */
static enum MHD_Result on_body_piece(struct http_server *s, struct MHD_Connection *c,
                                     struct req *r, const char *data, size_t n)
{
    if (r->answered) return MHD_YES;
    if (r->cs) netguard_bytes(&r->cs->g, n);
    /* a body of unknown length is charged as it grows */
    if (r->body.len + n > r->charged && r->body.len + n <= r->body.limit &&
        !charge(s, r, r->body.len + n - r->charged))
        return body_failed(s, c, r, 503, "too many request bodies in memory; retry later");
    switch (body_append(&r->body, data, n)) {
    case BODY_OK:
        return MHD_YES;
    case BODY_TOO_LARGE:
        body_free(&r->body);
        uncharge(s, r);
        return too_large(s, c, r, true);
    case BODY_NOMEM:
    default:
        return body_failed(s, c, r, 500, "out of memory while reading the body");
    }
}

/* Takes a compute slot for a render or intensities request whose body is
 * all here (a slow upload holds a socket and its bytes, never a slot).
 * True when it has one; otherwise *ret is the 503. */
static bool slot_taken(struct http_server *s, struct MHD_Connection *c, struct req *r,
                       enum MHD_Result *ret)
{
    const char *why = NULL;
    /* Answers wait in memory for clients that read them slowly (at
     * --min-rate at least): past --max-answer-memory no new one is made */
    if (s->cfg.max_answer_memory && atomic_load(&s->answer_bytes) > s->cfg.max_answer_memory)
        why = "too many answers waiting for their clients; retry later";
    else if (atomic_fetch_add(&s->heavy, 1) >= (int)s->cfg.max_inflight) {
        atomic_fetch_sub(&s->heavy, 1);
        why = "the server is busy; retry later";
    }
    if (!why) {
        r->heavy = true;
        return true;
    }
    body_free(&r->body);
    uncharge(s, r);
    *ret = refuse(s, c, r, 503, why, false);
    return false;
}

/* Gives the request its cancellation flag: the watchdog sets it at the
 * deadline (counted from the request's arrival, so time in the queue
 * counts) or when the client closes. */
static void watch(struct http_server *s, struct MHD_Connection *c, struct req *r,
                  struct handler_env *env)
{
    double deadline = s->cfg.deadline ? r->t0 + s->cfg.deadline : 0;
    if (deadline > 0 && now() >= deadline) {
        env->cancel = &expired;
        return;
    }
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
    struct watchdog_entry *we = r->st ? &r->st->wde : &r->wde;
    watchdog_add(s->wd, we, ci ? ci->connect_fd : -1, deadline);
    env->cancel = &we->flag;
    r->watched = true;
}

/* Phase 3: the whole body is in. Light endpoints are answered here; work
 * goes to a compute thread, and the connection waits suspended for it. */
static enum MHD_Result on_body_done(struct http_server *s, struct MHD_Connection *c,
                                    struct req *r, const char *url, const char *method,
                                    const char *version)
{
    if (r->answered) return MHD_YES;
    if (atomic_load(&r->done)) return finish(s, c, r);
    struct handler_env env = s->env;
    env.draining = atomic_load(&s->draining);
    env.deadline = s->cfg.deadline;
    struct handler_request hrq = {
        method, url, MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_TYPE),
        r->body.data, r->body.len, r->query,
        MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_IF_NONE_MATCH)};
    bool work = handler_endpoint_heavy(r->ep) && strcmp(method, "OPTIONS") != 0;
    if (!work) {
        /* probes, metrics, the document, the playground, preflights: answered
         * here, on the I/O thread, in microseconds, never behind a render */
        struct handler_response rs;
        handler_handle(&env, &hrq, &rs);
        body_free(&r->body);
        uncharge(s, r);
        return respond(s, c, r, &rs, false);
    }
    enum MHD_Result ret;
    if (!slot_taken(s, c, r, &ret)) return ret;
    /* A large intensities answer is streamed as it is printed, a large image
     * as it is compressed again (see "streamed answers" above) */
    if (http_streamable(r->ep, method, version, r->body.len)) {
        r->st = stream_new(s, c, r);
        env.stream = r->st != NULL;
        /* a stream may keep its numbers (or an image its compressed file,
         * then answered whole) within a quarter of the answers' memory
         * (made once, not again per block); they count in
         * --max-answer-memory with the rest of what it holds */
        env.stream_keep = s->cfg.max_answer_memory ? s->cfg.max_answer_memory / 4 : SIZE_MAX;
    }
    /* another render or intensities request is in flight: the cores are
     * already shared, and a second thread per request would only add its
     * start-up and the contention (the throughput with 4 connections is in
     * bench/RESULTS.md, `make bench`) */
    if (atomic_load(&s->heavy) > 1) env.threads = 1;
    watch(s, c, r, &env);
    if (r->cs) netguard_phase(s->guard, &r->cs->g, NETGUARD_WORK);
    r->jenv = env;
    r->jrq = hrq;
    r->c = c;
    r->job.run = compute;
    r->job.arg = r;
    MHD_suspend_connection(c);
    jobs_submit(s->jobs, &r->job);
    return MHD_YES;
}

/* MHD's access handler, in its three phases (headers, body pieces, end). */
static enum MHD_Result on_request(void *cls, struct MHD_Connection *c, const char *url,
                                  const char *method, const char *version,
                                  const char *upload_data, size_t *upload_data_size,
                                  void **con_cls)
{
    struct http_server *s = cls;
    struct req *r = *con_cls;
    if (!r || !r->started) return on_headers(s, c, r, con_cls, url, method);
    if (r == &oom_req) {
        *upload_data_size = 0;
        return MHD_YES;
    }
    if (*upload_data_size) {
        size_t n = *upload_data_size;
        *upload_data_size = 0;
        return on_body_piece(s, c, r, upload_data, n);
    }
    return on_body_done(s, c, r, url, method, version);
}

/* Appends src[0..n) to out as text no reader can take for more than it is:
 * printable ASCII as is (json: with " and \ escaped; text: space, " and \
 * as \xHH), whole UTF-8 sequences as is, every other byte (control bytes,
 * DEL, bytes that are not UTF-8) as \xHH (json: \u00HH for the controls). */
static size_t log_escape(char *out, size_t cap, const char *src, size_t n, bool json)
{
    size_t o = 0;
    const unsigned char *p = (const unsigned char *)src;
    for (size_t i = 0; i < n && o + 8 < cap;) {
        unsigned char ch = p[i];
        size_t len = 0;
        if (ch >= 0x21 && ch < 0x7f && ch != '"' && ch != '\\') len = 1;
        else if (ch == ' ' && json) len = 1;
        else if (ch >= 0xc2 && ch <= 0xf4) {
            /* a whole, shortest-form sequence (RFC 3629), no surrogates */
            size_t need = ch >= 0xf0 ? 4 : ch >= 0xe0 ? 3 : 2;
            bool okseq = i + need <= n;
            for (size_t k = 1; okseq && k < need; k++) okseq = (p[i + k] & 0xc0) == 0x80;
            if (okseq && ch == 0xe0) okseq = p[i + 1] >= 0xa0;
            if (okseq && ch == 0xed) okseq = p[i + 1] < 0xa0;
            if (okseq && ch == 0xf0) okseq = p[i + 1] >= 0x90;
            if (okseq && ch == 0xf4) okseq = p[i + 1] < 0x90;
            if (okseq) len = need;
        }
        if (len) {
            if (o + len + 1 >= cap) break;
            memcpy(out + o, p + i, len);
            o += len;
            i += len;
            continue;
        }
        if (json && (ch == '"' || ch == '\\')) {
            out[o++] = '\\';
            out[o++] = (char)ch;
        } else if (json && ch < 0x20) {
            o += (size_t)snprintf(out + o, cap - o, "\\u%04x", ch);
        } else if (json) {
            o += (size_t)snprintf(out + o, cap - o, "\\\\x%02x", ch);
        } else {
            o += (size_t)snprintf(out + o, cap - o, "\\x%02x", ch);
        }
        i++;
    }
    out[o] = '\0';
    return o;
}

/* An answer that did not leave whole because the server ended it: stopped
 * before it was sent (--drain-timeout) or the connection timed out. The
 * access log says so, so that its status is never a claim that the client
 * got that answer. (A client that left is logged 499 by finish().) */
static const char *unsent_why(enum MHD_RequestTerminationCode toe)
{
    switch (toe) {
    case MHD_REQUEST_TERMINATED_DAEMON_SHUTDOWN: return "the server stopped";
    case MHD_REQUEST_TERMINATED_TIMEOUT_REACHED: return "timed out";
    default: return NULL;
    }
}

static void access_log(const struct http_server *s, const struct req *r, double dt,
                       const char *unsent)
{
    if (s->cfg.quiet) return;
    char line[1600], m[80], p[1100];
    char st[8];
    log_escape(m, sizeof m, r->method, strlen(r->method), s->cfg.log_json);
    log_escape(p, sizeof p, r->path, strlen(r->path), s->cfg.log_json);
    int n;
    if (s->cfg.log_json) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        struct tm tm;
        gmtime_r(&ts.tv_sec, &tm);
        char when[40];
        strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%S", &tm);
        n = snprintf(line, sizeof line,
                     "{\"time\":\"%s.%03ldZ\",\"client\":\"%s\",\"method\":\"%s\",\"path\":\"%s\","
                     "\"status\":%d,\"bytes\":%zu,\"ms\":%.3f%s%s%s}\n",
                     when, ts.tv_nsec / 1000000L, r->client, m, p, r->status ? r->status : 0,
                     r->bytes, dt * 1e3, unsent ? ",\"unsent\":\"" : "", unsent ? unsent : "",
                     unsent ? "\"" : "");
    } else {
        if (r->status) snprintf(st, sizeof st, "%d", r->status);
        else snprintf(st, sizeof st, "-");
        n = snprintf(line, sizeof line, "phongd: %s %s %s %zu %.3fms%s%s%s\n", m, p, st,
                     r->bytes, dt * 1e3, unsent ? " (not sent: " : "", unsent ? unsent : "",
                     unsent ? ")" : "");
    }
    if (n > 0) {
        if ((size_t)n >= sizeof line) {
            n = (int)sizeof line - 1;
            line[n - 1] = '\n';
        }
        /* one write(2) per line so that lines from several threads never interleave */
        ssize_t w = write(STDERR_FILENO, line, (size_t)n);
        (void)w;
    }
}

static void on_completed(void *cls, struct MHD_Connection *c, void **con_cls,
                         enum MHD_RequestTerminationCode toe)
{
    (void)c;
    struct http_server *s = cls;
    struct req *r = *con_cls;
    if (!r) return;
    *con_cls = NULL;
    if (r == &oom_req) return;
    /* the connection waits for its next request line: --timeout from now */
    if (r->cs) netguard_phase(s->guard, &r->cs->g, NETGUARD_IDLE);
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
    access_log(s, r, dt, r->unsent ? r->unsent : r->status == 499 ? NULL : unsent_why(toe));
    if (r->heavy) atomic_fetch_sub(&s->heavy, 1);
    if (r->inflight) {
        atomic_fetch_sub(&s->inflight, 1);
        metrics_inflight_add(-1);
    }
    handler_response_free(&r->jrs);
    stream_destroy(r->st); /* one never handed to a response */
    body_free(&r->body);
    uncharge(s, r);
    mem_free(r->query);
    mem_free(r);
}

static void on_connection(void *cls, struct MHD_Connection *c, void **socket_context,
                          enum MHD_ConnectionNotificationCode toe)
{
    struct http_server *s = cls;
    if (toe == MHD_CONNECTION_NOTIFY_STARTED) {
        int n = atomic_fetch_add(&s->connections, 1) + 1;
        struct conn *cs = mem_calloc(1, sizeof *cs);
        if (cs) {
            atomic_fetch_add(&s->fresh, 1);
            const union MHD_ConnectionInfo *ci =
                MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
            cs->g.fd = -1;
            if (ci) netguard_add(s->guard, &cs->g, ci->connect_fd, s->tls_cert != NULL);
        }
        *socket_context = cs;
        /* over the limit: the oldest connection that has been reading its
         * headers for a second makes room (a slow-header flood cannot keep
         * the requests that arrive whole out) */
        if (n > (int)s->cfg.max_connections) netguard_evict(s->guard, 0.5);
    } else if (toe == MHD_CONNECTION_NOTIFY_CLOSED) {
        atomic_fetch_sub(&s->connections, 1);
        struct conn *cs = *socket_context;
        if (cs) {
            if (!cs->used) atomic_fetch_sub(&s->fresh, 1);
            netguard_remove(s->guard, &cs->g);
        }
        mem_free(cs);
        *socket_context = NULL;
    }
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    const struct http_server *s = cls;
    if (s->cfg.quiet) return;
    char line[512], esc[1200];
    int n = vsnprintf(line, sizeof line, fmt, ap);
    if (n <= 0) return;
    /* answer_and_close() closes that way on purpose */
    if (!strncmp(line, "Application reported internal error", 35)) return;
    size_t len = (size_t)n < sizeof line ? (size_t)n : sizeof line - 1;
    while (len && line[len - 1] == '\n') len--;
    /* MHD's messages may quote what a client sent */
    size_t e = log_escape(esc, sizeof esc - 1, line, len, false);
    esc[e++] = '\n';
    ssize_t w = write(STDERR_FILENO, "phongd: mhd: ", 13);
    w = write(STDERR_FILENO, esc, e);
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
    /* a private key others may read is no longer private: refuse to serve with it */
    struct stat st;
    if (stat(cfg->tls_key, &st) == 0 && (st.st_mode & (S_IRWXG | S_IRWXO))) {
        snprintf(err, errlen,
                 "--tls-key %s: the file is readable or writable by group or others (mode %04o); "
                 "chmod 600 it",
                 cfg->tls_key, (unsigned)(st.st_mode & 07777));
        return -1;
    }
    const char *prio = cfg->tls_priorities ? cfg->tls_priorities : HTTP_TLS_PRIORITIES;
    gnutls_priority_t pc;
    const char *where = NULL;
    int prc = gnutls_priority_init(&pc, prio, &where);
    if (prc < 0) {
        snprintf(err, errlen, "--tls-priorities: not a GnuTLS priority string (%s) at '%.40s'",
                 gnutls_strerror(prc), where ? where : prio);
        return -1;
    }
    gnutls_priority_deinit(pc);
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

/* Frees what http_start made before it failed (each part may be NULL). */
static void discard(struct http_server *s)
{
    jobs_stop(s->jobs);
    netguard_stop(s->guard);
    auth_limiter_free(s->limiter);
    pool_destroy(s->pool);
    cache_destroy(s->cache);
    watchdog_stop(s->wd);
    pthread_mutex_destroy(&s->stop_mu);
    tls_free(s);
    auth_free(s->auth);
    mem_free(s);
}

/* The server's own parts, before any socket: tokens, TLS keys, the
 * watchdog, the render pool, the cache and the counters. 0, or -1 with err
 * set (what was made stays in s for discard). */
static int make_parts(struct http_server *s, const struct config *cfg, char *err, size_t errlen)
{
    if (cfg->auth_token_file) {
        s->auth = auth_load(cfg->auth_token_file, err, errlen);
        if (!s->auth) {
            errno = EINVAL;
            return -1;
        }
    }
    if ((cfg->tls_cert || cfg->tls_key) && tls_load(s, cfg, err, errlen) != 0) {
        errno = EINVAL;
        return -1;
    }
    s->wd = watchdog_start(err, errlen);
    if (!s->wd) return -1;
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
    if (s->env.threads > 1) s->pool = pool_create_nice(s->env.threads - 1, (int)cfg->compute_nice);
    s->env.pool = s->pool;
    s->cache = cache_create(cfg->cache_bytes);
    if (cfg->cache_bytes && !s->cache) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    s->env.cache = s->cache;
    s->env.cors_origins = s->cfg.cors_origins;
    atomic_init(&s->draining, false);
    atomic_init(&s->inflight, 0);
    atomic_init(&s->heavy, 0);
    atomic_init(&s->connections, 0);
    atomic_init(&s->fresh, 0);
    atomic_init(&s->body_bytes, 0);
    atomic_init(&s->answer_bytes, 0);
    s->body_limit = cfg->max_body_memory ? cfg->max_body_memory
                                         : (size_t)cfg->max_inflight * cfg->limits.max_body;
    s->limiter = s->auth ? auth_limiter_create(cfg->auth_fail_limit) : NULL;
    return 0;
}

/* The address to listen on, from --bind and --port, into *ss; ORs
 * MHD_USE_IPv6 into *flags for an IPv6 one. NULL (err set, errno EINVAL)
 * when --bind is not an address. */
static struct sockaddr *listen_addr(const struct config *cfg, struct sockaddr_storage *ss,
                                    unsigned *flags, char *err, size_t errlen)
{
    memset(ss, 0, sizeof *ss);
    struct sockaddr_in *sin = (struct sockaddr_in *)ss;
    struct sockaddr_in6 *sin6 = (struct sockaddr_in6 *)ss;
    if (inet_pton(AF_INET, cfg->bind, &sin->sin_addr) == 1) {
        sin->sin_family = AF_INET;
        sin->sin_port = htons((uint16_t)cfg->port);
        return (struct sockaddr *)ss;
    }
    if (inet_pton(AF_INET6, cfg->bind, &sin6->sin6_addr) == 1) {
        sin6->sin6_family = AF_INET6;
        sin6->sin6_port = htons((uint16_t)cfg->port);
        *flags |= MHD_USE_IPv6;
        return (struct sockaddr *)ss;
    }
    snprintf(err, errlen, "--bind %s is not an IPv4 or IPv6 address", cfg->bind);
    errno = EINVAL;
    return NULL;
}

/* MHD_start_daemon with every option this server sets; NULL on failure. */
static struct MHD_Daemon *start_mhd(struct http_server *s, const struct config *cfg,
                                    unsigned flags, const struct sockaddr *sa, unsigned hard)
{
    /* HTTPS through MHD's own GnuTLS: the options only when asked for */
    struct MHD_OptionItem tls_opts[4] = {{MHD_OPTION_END, 0, NULL}};
    if (s->tls_cert) {
        flags |= MHD_USE_TLS;
        tls_opts[0] = (struct MHD_OptionItem){MHD_OPTION_HTTPS_MEM_KEY, 0, s->tls_key};
        tls_opts[1] = (struct MHD_OptionItem){MHD_OPTION_HTTPS_MEM_CERT, 0, s->tls_cert};
        tls_opts[2] = (struct MHD_OptionItem){
            MHD_OPTION_HTTPS_PRIORITIES, 0,
            (void *)(uintptr_t)(cfg->tls_priorities ? cfg->tls_priorities : HTTP_TLS_PRIORITIES)};
        tls_opts[3] = (struct MHD_OptionItem){MHD_OPTION_END, 0, NULL};
    }
    return MHD_start_daemon(
        flags, (uint16_t)cfg->port, NULL, NULL, &on_request, s, MHD_OPTION_EXTERNAL_LOGGER,
        &mhd_log, s, MHD_OPTION_SOCK_ADDR, sa,
        MHD_OPTION_CONNECTION_LIMIT, (unsigned int)hard, MHD_OPTION_CONNECTION_TIMEOUT,
        (unsigned int)cfg->timeout, MHD_OPTION_NOTIFY_COMPLETED, &on_completed, s,
        MHD_OPTION_NOTIFY_CONNECTION, &on_connection, s, MHD_OPTION_LISTEN_BACKLOG_SIZE, (unsigned int)1024,
        MHD_OPTION_URI_LOG_CALLBACK, &on_uri, s,
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, conn_memory(cfg->max_url), MHD_OPTION_ARRAY, tls_opts,
        MHD_OPTION_END);
}

struct http_server *http_start(const struct config *cfg, char *err, size_t errlen)
{
    struct http_server *s = mem_calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    s->cfg = *cfg;
    if (pthread_mutex_init(&s->stop_mu, NULL) != 0) {
        snprintf(err, errlen, "cannot make a mutex");
        mem_free(s);
        return NULL;
    }
    if (make_parts(s, cfg, err, errlen) != 0) goto fail;

    /* one I/O thread (epoll) for every socket; the work goes to s->jobs */
    unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_ALLOW_SUSPEND_RESUME;
    if (!cfg->quiet) flags |= MHD_USE_ERROR_LOG;
    struct sockaddr_storage ss;
    const struct sockaddr *sa = listen_addr(cfg, &ss, &flags, err, errlen);
    if (!sa) goto fail;
    /* MHD's own hard limit sits above ours, so that the connections between
     * the two get a fast 503 from on_request() instead of a reset or a hang */
    unsigned slack = cfg->max_connections / 4 > 16 ? cfg->max_connections / 4 : 16;
    unsigned linger = slack;
    unsigned hard = fit_fd_limit(cfg->max_connections + slack + linger);
    if (hard > cfg->max_connections + slack) hard = cfg->max_connections + slack;
    struct netguard_config gc = {(double)cfg->header_timeout, (double)cfg->timeout,
                                 (uint64_t)cfg->min_rate, (double)cfg->min_rate_window, linger,
                                 cfg->max_connections};
    s->guard = netguard_start(&gc, err, errlen);
    s->jobs = s->guard ? jobs_start(cfg->threads ? cfg->threads : 1, (int)cfg->compute_nice, err, errlen) : NULL;
    if (!s->jobs) goto fail;
    s->d = start_mhd(s, cfg, flags, sa, hard);
    if (!s->d) {
        snprintf(err, errlen, "cannot listen on %s port %u: %s", cfg->bind, cfg->port,
                 strerror(errno));
        goto fail;
    }
    const union MHD_DaemonInfo *di = MHD_get_daemon_info(s->d, MHD_DAEMON_INFO_BIND_PORT);
    s->port = di ? di->port : cfg->port;
    return s;
fail:;
    int e = errno;
    discard(s);
    errno = e;
    return NULL;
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

int http_drain(struct http_server *s, unsigned max_seconds)
{
    if (!s || s->quiesced) return 0;
    atomic_store(&s->draining, true);
    double start = now(), end = max_seconds ? start + max_seconds : DBL_MAX;
    /* 1. take what already waits in the backlog: those clients connected
     * before the signal. The backlog empties as soon as a pool thread is
     * free to accept. Bounded by DRAIN_BACKLOG_SECONDS, not by the backlog
     * running dry: clients that keep reconnecting would otherwise keep the
     * daemon accepting long after the signal. The window counts only time
     * when a server thread is free to accept: while every one of them is
     * busy with a request (a long render), the connections that wait were
     * made before the signal and would be reset if the socket closed now;
     * the whole drain stays bounded by max_seconds. */
    double window = max_seconds && max_seconds / 2.0 < DRAIN_BACKLOG_SECONDS ? max_seconds / 2.0
                                                                             : DRAIN_BACKLOG_SECONDS;
    double backlog_end = start + window;
    int quiet = 0;
    while (quiet < 3 && now() < end - 0.5) {
        double t = now();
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
     * flight as soon as their headers are in; one that sends nothing is given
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
    /* past the drain's bound: what is still worked on or queued stops at
     * its next chunk instead of being finished for nobody (http_stop closes
     * the connections once the compute threads are done) */
    int left = atomic_load(&s->inflight);
    if (left > 0) watchdog_cancel_all(s->wd, WATCHDOG_STOPPING);
    /* let the last responses leave the socket buffers */
    nap(20);
    return left;
}

void http_stop(struct http_server *s)
{
    if (!s) return;
    /* every compute thread finishes and resumes its connection, then MHD
     * closes them all; a stream asks for no more blocks from here on (its
     * client sees the transfer cut) */
    pthread_mutex_lock(&s->stop_mu);
    s->stopping = true;
    pthread_mutex_unlock(&s->stop_mu);
    jobs_stop(s->jobs);
    if (s->d) MHD_stop_daemon(s->d);
    netguard_stop(s->guard);
    auth_limiter_free(s->limiter);
    pool_destroy(s->pool);
    if (s->quiesced && s->quiesced_fd != MHD_INVALID_SOCKET) close(s->quiesced_fd);
    cache_destroy(s->cache);
    watchdog_stop(s->wd);
    tls_free(s);
    auth_free(s->auth);
    pthread_mutex_destroy(&s->stop_mu);
    mem_free(s);
}

int http_reload(struct http_server *s, char *err, size_t errlen)
{
    if (!s->auth) return 0;
    return auth_reload(s->auth, err, errlen);
}
