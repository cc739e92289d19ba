/* config.c -- defaults, then PHONGD_<NAME> environment variables, then argv. */
#include "service/config.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

enum opt_kind { OPT_STR, OPT_UINT, OPT_SIZE, OPT_PIXELS, OPT_FLAG, OPT_ORIGIN, OPT_U64, OPT_FILE,
                OPT_TEXT, OPT_LOGFMT };

struct opt {
    const char *name; /* the long option without "--"; env name is PHONGD_ + upper(name) */
    enum opt_kind kind;
    size_t off;       /* offsetof into struct config */
    unsigned long long min, max;
};

#define OFF(m) offsetof(struct config, m)
static const struct opt opts[] = {
    {"bind", OPT_STR, OFF(bind), 0, 0},
    {"port", OPT_UINT, OFF(port), 0, 65535},
    {"threads", OPT_UINT, OFF(threads), 1, 1024},
    {"compute-nice", OPT_UINT, OFF(compute_nice), 0, 19},
    {"max-body", OPT_SIZE, OFF(limits.max_body), 1, (unsigned long long)1 << 40},
    {"max-pixels", OPT_PIXELS, OFF(limits.max_pixels), 1, (unsigned long long)1 << 40},
    {"max-points", OPT_SIZE, OFF(limits.max_points), 1, (unsigned long long)1 << 32},
    {"max-lights", OPT_SIZE, OFF(limits.max_lights), 0, 1u << 20},
    {"max-work", OPT_U64, OFF(limits.max_work), 1, (unsigned long long)1 << 62},
    {"deadline", OPT_UINT, OFF(deadline), 0, 86400},
    {"drain-timeout", OPT_UINT, OFF(drain_timeout), 0, 86400},
    {"release-idle", OPT_UINT, OFF(release_idle), 0, 86400},
    {"auth-token-file", OPT_FILE, OFF(auth_token_file), 0, 0},
    {"metrics-public", OPT_FLAG, OFF(metrics_public), 0, 0},
    {"tls-cert", OPT_FILE, OFF(tls_cert), 0, 0},
    {"tls-key", OPT_FILE, OFF(tls_key), 0, 0},
    {"max-inflight", OPT_UINT, OFF(max_inflight), 1, 1u << 20},
    {"timeout", OPT_UINT, OFF(timeout), 0, 86400},
    {"max-connections", OPT_UINT, OFF(max_connections), 1, 1u << 20},
    {"cache-bytes", OPT_SIZE, OFF(cache_bytes), 0, (unsigned long long)1 << 40},
    {"max-url", OPT_SIZE, OFF(max_url), 256, 1u << 20},
    {"cors-origin", OPT_ORIGIN, OFF(cors_origins), 0, 0},
    {"header-timeout", OPT_UINT, OFF(header_timeout), 0, 86400},
    {"min-rate", OPT_SIZE, OFF(min_rate), 0, (unsigned long long)1 << 40},
    {"min-rate-window", OPT_UINT, OFF(min_rate_window), 1, 3600},
    {"max-body-memory", OPT_SIZE, OFF(max_body_memory), 0, (unsigned long long)1 << 44},
    {"max-answer-memory", OPT_SIZE, OFF(max_answer_memory), 0, (unsigned long long)1 << 44},
    {"auth-fail-limit", OPT_UINT, OFF(auth_fail_limit), 0, 1u << 20},
    {"tls-priorities", OPT_TEXT, OFF(tls_priorities), 0, 0},
    {"log-format", OPT_LOGFMT, OFF(log_json), 0, 0},
    {"quiet", OPT_FLAG, OFF(quiet), 0, 0},
    {"help", OPT_FLAG, OFF(help), 0, 0},
    {"version", OPT_FLAG, OFF(version), 0, 0},
};

const char *config_usage(void)
{
    return "usage: phongd [options]                      serve HTTP\n"
           "       phongd render SCENE.json -o OUT.png   render once ('-' = stdin/stdout)\n"
           "       phongd intensities SCENE.json         intensities once, JSON on stdout\n"
           "       phongd tiles ...                      see phongd tiles --help\n"
           "options (each also from the environment, e.g. PHONGD_PORT=8080):\n"
           "  --bind ADDR            address to listen on (127.0.0.1)\n"
           "  --port N               TCP port, 0 picks a free one (8080)\n"
           "  --threads N            compute threads, and threads one render may use; one more\n"
           "                         thread does all the I/O (number of cores)\n"
           "  --compute-nice N       the compute threads run this much nicer (0-19) than\n"
           "                         the I/O thread, which answers probes first (10)\n"
           "  --max-body BYTES       largest request body, K/M/G suffixes (8M)\n"
           "  --max-pixels N|WxH     largest width*height (4096x4096)\n"
           "  --max-points N         most points per /v1/intensities (1000000)\n"
           "  --max-lights N         most lights per scene (64)\n"
           "  --max-work N           most work per request, K/M/G suffixes (2G = 2^31):\n"
           "                         width*height*samples^2*(1+lights) of a render's region,\n"
           "                         points*(1+lights) of intensities, ambient lights not counted\n"
           "  --deadline SECONDS     a render or intensities request still running after\n"
           "                         this is abandoned with 503, 0 = none (30)\n"
           "  --drain-timeout SECONDS  on SIGTERM or SIGINT, the requests in flight and\n"
           "                         queued are finished for at most this long, then cut\n"
           "                         (their connections close unanswered), 0 = no bound (30)\n"
           "  --release-idle SECONDS after this long with no request being worked on, the\n"
           "                         memory kept for the next request goes back to the\n"
           "                         kernel, 0 = keep it (10)\n"
           "  --auth-token-file FILE require Authorization: Bearer with one of the tokens in\n"
           "                         FILE (one a line, reread on SIGHUP); /healthz, /readyz open\n"
           "  --metrics-public       /metrics needs no token\n"
           "  --tls-cert FILE        serve HTTPS with this PEM certificate (chain) ...\n"
           "  --tls-key FILE         ... and this PEM private key (both or neither)\n"
           "  --max-inflight N       requests handled at once, more get 503 (64)\n"
           "  --timeout SECONDS      idle connections are closed after this (30)\n"
           "  --max-connections N    open connections, more get a fast 503 (1000)\n"
           "  --cache-bytes BYTES    response cache for renders and intensities, 0 = off (64M)\n"
           "  --max-url BYTES        longest URL (path and query) of a request, more is 414 (16K)\n"
           "  --cors-origin ORIGIN   allow this origin (https://host[:port], or *) to call\n"
           "                         the API from a browser; repeatable (off)\n"
           "  --header-timeout SECONDS  a request line and headers not all in after this\n"
           "                         get 408 and the connection is closed, 0 = none (10)\n"
           "  --min-rate BYTES       an upload or a download slower than this many bytes a\n"
           "                         second over a window is closed, 0 = none (1K)\n"
           "  --min-rate-window SECONDS  the window --min-rate is measured over (10)\n"
           "  --max-body-memory BYTES  request bodies held at once (arriving, queued, worked\n"
           "                         on); more get 503; 0 = max-inflight x max-body (0)\n"
           "  --max-answer-memory BYTES  answers made and still being sent, held at once;\n"
           "                         past it new renders and intensities get 503, 0 = no\n"
           "                         bound (256M)\n"
           "  --auth-fail-limit N    after N 401s in a minute from one address, its requests\n"
           "                         get 429 for the rest of that minute, 0 = no limit (10)\n"
           "  --tls-priorities STR   the GnuTLS priority string of HTTPS; the default is TLS\n"
           "                         1.2 and 1.3 with forward-secret AEAD suites only\n"
           "                         (Mozilla intermediate)\n"
           "  --log-format text|json the access log's lines: text, or one JSON object a\n"
           "                         line (text)\n"
           "  --quiet                no access log on stderr\n"
           "  --help, --version\n";
}

static void set_defaults(struct config *c)
{
    memset(c, 0, sizeof *c);
    snprintf(c->bind, sizeof c->bind, "%s", "127.0.0.1");
    c->port = PHONGD_DEFAULT_PORT;
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    c->threads = n > 0 && n <= 1024 ? (unsigned)n : 1;
    c->compute_nice = PHONGD_DEFAULT_COMPUTE_NICE;
    c->limits = limits_default();
    c->max_inflight = PHONGD_DEFAULT_MAX_INFLIGHT;
    c->timeout = PHONGD_DEFAULT_TIMEOUT;
    c->max_connections = PHONGD_DEFAULT_MAX_CONNECTIONS;
    c->cache_bytes = PHONGD_DEFAULT_CACHE_BYTES;
    c->max_url = PHONGD_DEFAULT_MAX_URL;
    c->deadline = PHONGD_DEFAULT_DEADLINE;
    c->drain_timeout = PHONGD_DEFAULT_DRAIN_TIMEOUT;
    c->release_idle = PHONGD_DEFAULT_RELEASE_IDLE;
    c->header_timeout = PHONGD_DEFAULT_HEADER_TIMEOUT;
    c->min_rate = PHONGD_DEFAULT_MIN_RATE;
    c->min_rate_window = PHONGD_DEFAULT_MIN_RATE_WINDOW;
    c->auth_fail_limit = PHONGD_DEFAULT_AUTH_FAIL_LIMIT;
    c->max_answer_memory = PHONGD_DEFAULT_MAX_ANSWER_MEMORY;
}

/* One origin of --cors-origin: "*", or http(s)://host[:port] with nothing after. */
static bool origin_ok(const char *o, size_t n)
{
    if (n == 1 && o[0] == '*') return true;
    size_t scheme = !strncmp(o, "https://", 8) ? 8 : !strncmp(o, "http://", 7) ? 7 : 0;
    if (!scheme || n == scheme) return false;
    for (size_t i = scheme; i < n; i++) {
        unsigned char ch = (unsigned char)o[i];
        if (ch <= 0x20 || ch >= 0x7f || ch == '/' || ch == '*' || ch == '"') return false;
    }
    return true;
}

/* Appends a comma-separated list of origins to c->cors_origins. */
static int add_origins(struct config *c, const char *val, const char *from, char *err,
                       size_t errlen)
{
    if (!strncmp(from, "command line", 12) && !c->cors_from_cli) {
        c->cors_from_cli = true;
        c->cors_origins[0] = '\0'; /* the command line replaces the environment's list */
    }
    const char *p = val ? val : "";
    do {
        size_t n = strcspn(p, ",");
        if (!origin_ok(p, n)) {
            snprintf(err, errlen,
                     "%s: --cors-origin needs * or an origin such as https://example.com:8443 "
                     "(scheme, host, optional port, no path), got '%.*s'",
                     from, (int)n, p);
            return -1;
        }
        size_t have = strlen(c->cors_origins);
        if (have + n + 2 > sizeof c->cors_origins) {
            snprintf(err, errlen, "%s: --cors-origin: too many origins", from);
            return -1;
        }
        if (have) c->cors_origins[have++] = ',';
        memcpy(c->cors_origins + have, p, n);
        c->cors_origins[have + n] = '\0';
        p += n;
    } while (*p++ == ',');
    return 0;
}

/* An unsigned decimal, optionally followed by a K/M/G (binary) suffix when sized. */
static int parse_num(const char *s, bool sized, unsigned long long *out)
{
    if (!s || *s < '0' || *s > '9') return -1;
    errno = 0;
    char *end;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno) return -1;
    unsigned shift = 0;
    if (sized && *end) {
        switch (*end) {
        case 'k': case 'K': shift = 10; break;
        case 'm': case 'M': shift = 20; break;
        case 'g': case 'G': shift = 30; break;
        default: return -1;
        }
        end++;
        if (*end == 'i' || *end == 'I') end++;
        if (*end == 'b' || *end == 'B') end++;
    }
    if (*end) return -1;
    if (shift && v > (~0ull >> shift)) return -1;
    *out = v << shift;
    return 0;
}

/* Sets an option that takes a word, not a number (a flag, a file, a text,
 * an address, an origin list, a log format). 0, or -1 with err set. */
static int set_word(struct config *c, const struct opt *o, const char *val, const char *from,
                    char *err, size_t errlen)
{
    char *base = (char *)c;
    switch (o->kind) {
    case OPT_FLAG:
        if (val && strcmp(val, "1") && strcmp(val, "true") && strcmp(val, "yes") &&
            strcmp(val, "0") && strcmp(val, "false") && strcmp(val, "no") && *val) {
            snprintf(err, errlen, "%s: %s takes no value (or 0/1), got '%s'", from, o->name, val);
            return -1;
        }
        *(bool *)(base + o->off) =
            !val || !(!strcmp(val, "0") || !strcmp(val, "false") || !strcmp(val, "no") || !*val);
        return 0;
    case OPT_ORIGIN:
        return add_origins(c, val, from, err, errlen);
    case OPT_FILE:
        if (!val || !*val) {
            snprintf(err, errlen, "%s: --%s needs a file name", from, o->name);
            return -1;
        }
        *(const char **)(base + o->off) = val;
        return 0;
    case OPT_TEXT:
        if (!val || !*val) {
            snprintf(err, errlen, "%s: --%s needs a value", from, o->name);
            return -1;
        }
        *(const char **)(base + o->off) = val;
        return 0;
    case OPT_LOGFMT:
        if (val && !strcmp(val, "json")) c->log_json = true;
        else if (val && !strcmp(val, "text")) c->log_json = false;
        else {
            snprintf(err, errlen, "%s: --%s takes text or json, got '%s'", from, o->name,
                     val ? val : "");
            return -1;
        }
        return 0;
    case OPT_STR:
    default:
        if (!val || !*val || strlen(val) >= sizeof c->bind) {
            snprintf(err, errlen, "%s: --%s needs an address", from, o->name);
            return -1;
        }
        snprintf(c->bind, sizeof c->bind, "%s", val);
        return 0;
    }
}

/* The number an option of a numeric kind was given: a count, a size with
 * an optional suffix, or pixels as N or WxH. 0, or -1 when val is not one. */
static int opt_number(enum opt_kind kind, const char *val, unsigned long long *v)
{
    if (kind == OPT_UINT) return parse_num(val, false, v);
    if (kind != OPT_PIXELS) return parse_num(val, true, v);
    const char *x = val ? strpbrk(val, "xX") : NULL;
    if (!x) return parse_num(val, false, v);
    char w[32];
    unsigned long long a, b;
    size_t n = (size_t)(x - val);
    if (n == 0 || n >= sizeof w) return -1;
    memcpy(w, val, n);
    w[n] = '\0';
    if (parse_num(w, false, &a) || parse_num(x + 1, false, &b)) return -1;
    if (a && b > ~0ull / a) return -1;
    *v = a * b;
    return 0;
}

static int set_opt(struct config *c, const struct opt *o, const char *val, const char *from,
                   char *err, size_t errlen)
{
    char *base = (char *)c;
    unsigned long long v = 0;
    switch (o->kind) {
    case OPT_UINT:
    case OPT_SIZE:
    case OPT_U64:
    case OPT_PIXELS:
        break;
    default:
        return set_word(c, o, val, from, err, errlen);
    }
    if (opt_number(o->kind, val, &v) != 0) {
        snprintf(err, errlen, "%s: --%s needs a number, got '%s'", from, o->name, val ? val : "");
        return -1;
    }
    if (v < o->min || v > o->max) {
        snprintf(err, errlen, "%s: --%s must be in [%llu, %llu], got %s", from, o->name, o->min,
                 o->max, val);
        return -1;
    }
    if (o->off == OFF(deadline)) c->deadline_set = true;
    switch (o->kind) {
    case OPT_UINT: *(unsigned *)(base + o->off) = (unsigned)v; break;
    case OPT_SIZE: *(size_t *)(base + o->off) = (size_t)v; break;
    case OPT_PIXELS:
    case OPT_U64: *(uint64_t *)(base + o->off) = v; break;
    default: break;
    }
    return 0;
}

static const struct opt *find_opt(const char *name, size_t n)
{
    for (size_t i = 0; i < sizeof opts / sizeof opts[0]; i++)
        if (strlen(opts[i].name) == n && !strncmp(opts[i].name, name, n)) return &opts[i];
    return NULL;
}

/* PHONGD_MAX_BODY -> "max-body" */
static const struct opt *find_env_opt(const char *var, size_t n)
{
    char name[64];
    if (n >= sizeof name) return NULL;
    for (size_t i = 0; i < n; i++) {
        char ch = var[i];
        name[i] = ch == '_' ? '-' : (ch >= 'A' && ch <= 'Z') ? (char)(ch - 'A' + 'a') : '\x01';
    }
    name[n] = '\0';
    const struct opt *o = find_opt(name, n);
    /* --help and --version are not taken from the environment */
    if (o && (o->off == OFF(help) || o->off == OFF(version))) return NULL;
    return o;
}

int config_parse(int argc, char **argv, char **env, struct config *cfg, char *err, size_t errlen)
{
    set_defaults(cfg);
    if (errlen) err[0] = '\0';
    for (char **e = env; e && *e; e++) {
        if (strncmp(*e, "PHONGD_", 7)) continue;
        const char *eq = strchr(*e, '=');
        if (!eq) continue;
        const char *var = *e + 7;
        const struct opt *o = find_env_opt(var, (size_t)(eq - var));
        if (!o) continue; /* PHONGD_FAIL_ALLOC and others belong to someone else */
        char from[80];
        snprintf(from, sizeof from, "environment %.*s", (int)(eq - *e), *e);
        if (set_opt(cfg, o, eq + 1, from, err, errlen)) return -1;
    }
    bool only_args = false;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (only_args || a[0] != '-' || !strcmp(a, "-")) {
            if (cfg->nargs == PHONGD_CONFIG_MAX_ARGS) {
                snprintf(err, errlen, "too many arguments");
                return -1;
            }
            cfg->args[cfg->nargs++] = a;
            continue;
        }
        if (!strcmp(a, "--")) {
            only_args = true;
            continue;
        }
        if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            if (i + 1 >= argc) {
                snprintf(err, errlen, "%s needs a file name", a);
                return -1;
            }
            cfg->output = argv[++i];
            continue;
        }
        if (!strcmp(a, "-h")) a = "--help";
        if (strncmp(a, "--", 2)) {
            snprintf(err, errlen, "unknown option '%s' (try --help)", a);
            return -1;
        }
        const char *name = a + 2;
        const char *eq = strchr(name, '=');
        size_t n = eq ? (size_t)(eq - name) : strlen(name);
        const struct opt *o = find_opt(name, n);
        if (!o) {
            snprintf(err, errlen, "unknown option '%s' (try --help)", a);
            return -1;
        }
        const char *val = eq ? eq + 1 : NULL;
        if (!val && o->kind != OPT_FLAG) {
            if (i + 1 >= argc) {
                snprintf(err, errlen, "--%s needs a value", o->name);
                return -1;
            }
            val = argv[++i];
        }
        if (set_opt(cfg, o, val, "command line", err, errlen)) return -1;
    }
    return 0;
}
