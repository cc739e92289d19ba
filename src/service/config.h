/* config.h -- the daemon's settings: command line, then environment, then defaults.
 *
 * Every limit the service enforces lives in struct limits (scene.h), so the
 * scene validator and the HTTP layer read the same numbers.
 */
#ifndef PHONGD_CONFIG_H
#define PHONGD_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "scene.h" /* struct limits */

/* The daemon's whole configuration (config.c): defaults, then PHONGD_<NAME>
 * environment variables, then the command line. */
#define PHONGD_DEFAULT_PORT            8080u
#define PHONGD_DEFAULT_COMPUTE_NICE    10u   /* compute threads' nice value over the I/O thread's */
#define PHONGD_DEFAULT_MAX_INFLIGHT    64u   /* requests past their headers at once */
#define PHONGD_DEFAULT_TIMEOUT         30u   /* idle connection seconds */
#define PHONGD_DEFAULT_MAX_CONNECTIONS 1000u /* more get a fast 503 */
#define PHONGD_DEFAULT_MAX_URL         (16u * 1024u) /* request-target bytes; more is 414 */
#define PHONGD_DEFAULT_CACHE_BYTES     ((size_t)64 << 20) /* --cache-bytes, 0 = off */
#define PHONGD_DEFAULT_DEADLINE        30u   /* seconds a render or intensities request may take */
#define PHONGD_DEFAULT_DRAIN_TIMEOUT   30u   /* seconds SIGTERM waits for the requests in flight */
#define PHONGD_DEFAULT_RELEASE_IDLE    10u   /* idle seconds before kept memory is returned */
#define PHONGD_DEFAULT_HEADER_TIMEOUT  10u   /* seconds for a request line and headers; more is 408 */
#define PHONGD_DEFAULT_MIN_RATE        1024u /* bytes a second an upload or a download keeps up */
#define PHONGD_DEFAULT_MIN_RATE_WINDOW 10u   /* seconds over which --min-rate is measured */
#define PHONGD_DEFAULT_AUTH_FAIL_LIMIT 10u
#define PHONGD_DEFAULT_MAX_ANSWER_MEMORY ((size_t)256 << 20) /* answers waiting for their clients */   /* 401s a minute from one address before 429 */
#define PHONGD_CONFIG_MAX_ARGS 8

struct config {
    char bind[64];            /* --bind: an IPv4 or IPv6 address literal */
    unsigned port;            /* --port: 0 = any free port */
    unsigned threads;         /* --threads: compute threads, and core threads per render */
    unsigned compute_nice;    /* --compute-nice: added to the compute threads' nice value */
    struct limits limits;     /* --max-body, --max-pixels, --max-points, --max-lights, --max-work */
    unsigned max_inflight;    /* --max-inflight: more requests at once get 503 */
    unsigned timeout;         /* --timeout: idle seconds before a connection is closed */
    unsigned max_connections; /* --max-connections */
    size_t cache_bytes;       /* --cache-bytes: the response cache's size, 0 = off */
    size_t max_url;           /* --max-url: longest request-target (path and query), more is 414 */
    char cors_origins[1024];  /* --cors-origin, repeatable: the allowed origins, comma-separated
                               * ("*" = any); "" = CORS off */
    bool cors_from_cli;       /* (parsing) a --cors-origin was seen: the environment's is replaced */
    unsigned deadline;        /* --deadline: seconds from the headers to the answer, 0 = none */
    unsigned drain_timeout;   /* --drain-timeout: seconds SIGTERM waits for the requests in
                                 flight before it cuts them, 0 = as long as they take */
    unsigned release_idle;    /* --release-idle: seconds without a request before the
                                 kept free memory is returned, 0 = never */
    bool deadline_set;        /* --deadline (or PHONGD_DEADLINE) was given: the one-shot
                                 commands keep a deadline only then */
    const char *auth_token_file; /* --auth-token-file, NULL = no tokens required */
    bool metrics_public;      /* --metrics-public: /metrics without a token */
    const char *tls_cert, *tls_key; /* --tls-cert, --tls-key: PEM files, NULL = plain HTTP */
    unsigned header_timeout;  /* --header-timeout: seconds for the request line and headers,
                                 408 after; 0 = none */
    size_t min_rate;          /* --min-rate: bytes/s an upload or download keeps, 0 = none */
    unsigned min_rate_window; /* --min-rate-window: the seconds it is measured over */
    size_t max_body_memory;   /* --max-body-memory: bytes of request bodies held at once
                                 (arriving, queued, worked on); 0 = max_inflight * max_body */
    size_t max_answer_memory; /* --max-answer-memory: bytes of answers made and not yet sent;
                                 past it new work gets 503 */
    unsigned auth_fail_limit; /* --auth-fail-limit: 401s a minute from one address, then
                                 429 for the rest of the minute; 0 = no limit */
    const char *tls_priorities; /* --tls-priorities: a GnuTLS priority string, NULL = the
                                   Mozilla intermediate profile (http.h) */
    bool log_json;            /* --log-format json: one JSON object a line */
    bool quiet;               /* --quiet: no access log */
    bool help, version;       /* --help, --version were given */
    const char *output;       /* -o FILE (one-shot render), NULL if absent */
    const char *args[PHONGD_CONFIG_MAX_ARGS]; /* positional arguments, in order */
    size_t nargs;
};

/* Fills *cfg from the defaults, then env (a NULL-terminated "NAME=value"
 * array such as environ; may be NULL), then argv[1..argc-1] ("--name value"
 * or "--name=value"; sizes take K/M/G suffixes, --max-pixels also WxH).
 * Returns 0, or -1 with a one-line message in err (errlen bytes) for an
 * unknown option or a bad value. argv strings are referenced, not copied. */
int config_parse(int argc, char **argv, char **env, struct config *cfg, char *err,
                 size_t errlen);

/* The --help text. */
const char *config_usage(void);

#endif
