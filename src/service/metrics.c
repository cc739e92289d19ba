/* metrics.c -- atomic counters and their Prometheus text (see metrics.h). */
#include "service/metrics.h"

#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <string.h>

#include "util/body.h"

#define NEP METRICS_MAX_ENDPOINTS
static const int codes[] = {200, 204, 304, 400, 401, 404, 405, 413, 414, 415, 422, 499, 500, 503};
#define NCODE (sizeof codes / sizeof codes[0] + 1) /* + "any other code" */
static const double buckets[] = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                 0.25,  0.5,    1,     2.5,  5,     10};
#define NBUCKET (sizeof buckets / sizeof buckets[0])

static atomic_uint_fast64_t requests[NEP][NCODE];
static atomic_uint_fast64_t other_code_seen[NEP]; /* last unusual code, for its label */
static atomic_uint_fast64_t hist[NEP][NBUCKET + 1]; /* + the +Inf bucket */
static atomic_uint_fast64_t hist_sum_us[NEP];       /* microseconds */
static atomic_uint_fast64_t pixels;
static atomic_uint_fast64_t deadline_exceeded, client_gone;
static atomic_uint_fast64_t slow_upload, slow_download, header_timeouts, auth_throttled;
static atomic_int_fast64_t inflight;
static atomic_uint_fast64_t cache_hits, cache_misses, cache_bytes;

void metrics_request(int endpoint, int status, double seconds)
{
    if (endpoint < 0 || endpoint >= NEP) return;
    int e = endpoint;
    size_t c = NCODE - 1;
    for (size_t i = 0; i < NCODE - 1; i++)
        if (codes[i] == status) c = i;
    if (c == NCODE - 1) atomic_store(&other_code_seen[e], (uint_fast64_t)status);
    atomic_fetch_add_explicit(&requests[e][c], 1, memory_order_relaxed);
    size_t b = 0;
    while (b < NBUCKET && seconds > buckets[b]) b++;
    atomic_fetch_add_explicit(&hist[e][b], 1, memory_order_relaxed);
    if (seconds < 0) seconds = 0;
    atomic_fetch_add_explicit(&hist_sum_us[e], (uint_fast64_t)(seconds * 1e6 + 0.5),
                              memory_order_relaxed);
}

void metrics_deadline_exceeded(void)
{
    atomic_fetch_add_explicit(&deadline_exceeded, 1, memory_order_relaxed);
}

void metrics_client_gone(void) { atomic_fetch_add_explicit(&client_gone, 1, memory_order_relaxed); }
void metrics_slow_client(int upload)
{
    atomic_fetch_add_explicit(upload ? &slow_upload : &slow_download, 1, memory_order_relaxed);
}
void metrics_header_timeout(void)
{
    atomic_fetch_add_explicit(&header_timeouts, 1, memory_order_relaxed);
}
void metrics_auth_throttled(void)
{
    atomic_fetch_add_explicit(&auth_throttled, 1, memory_order_relaxed);
}

void metrics_pixels(uint64_t n) { atomic_fetch_add_explicit(&pixels, n, memory_order_relaxed); }

void metrics_inflight_add(int delta)
{
    atomic_fetch_add_explicit(&inflight, delta, memory_order_relaxed);
}

int64_t metrics_inflight(void) { return (int64_t)atomic_load(&inflight); }

void metrics_cache_lookup(int hit)
{
    atomic_fetch_add_explicit(hit ? &cache_hits : &cache_misses, 1, memory_order_relaxed);
}

void metrics_cache_bytes(uint64_t bytes) { atomic_store(&cache_bytes, bytes); }

void metrics_reset(void)
{
    for (int e = 0; e < NEP; e++) {
        for (size_t c = 0; c < NCODE; c++) atomic_store(&requests[e][c], 0);
        for (size_t b = 0; b <= NBUCKET; b++) atomic_store(&hist[e][b], 0);
        atomic_store(&hist_sum_us[e], 0);
        atomic_store(&other_code_seen[e], 0);
    }
    atomic_store(&pixels, 0);
    atomic_store(&deadline_exceeded, 0);
    atomic_store(&client_gone, 0);
    atomic_store(&slow_upload, 0);
    atomic_store(&slow_download, 0);
    atomic_store(&header_timeouts, 0);
    atomic_store(&auth_throttled, 0);
    atomic_store(&inflight, 0);
    atomic_store(&cache_hits, 0);
    atomic_store(&cache_misses, 0);
    atomic_store(&cache_bytes, 0);
}

static int put(struct body *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int put(struct body *b, const char *fmt, ...)
{
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (n < 0 || (size_t)n >= sizeof line) return -1;
    return body_append(b, line, (size_t)n) == BODY_OK ? 0 : -1;
}

/* phongd_requests_total: the answers by endpoint and status code. */
static int put_requests(struct body *b, const char *const *ep_names, int nep)
{
    int r = 0;
    r |= put(b, "# HELP phongd_requests_total Requests answered, by endpoint and status code.\n"
                 "# TYPE phongd_requests_total counter\n");
    for (int e = 0; e < nep; e++) {
        for (size_t c = 0; c < NCODE; c++) {
            uint64_t v = atomic_load(&requests[e][c]);
            if (c < NCODE - 1) {
                /* always show the common successes so the series exist from the start */
                if (v == 0 && codes[c] != 200) continue;
                r |= put(b, "phongd_requests_total{endpoint=\"%s\",code=\"%d\"} %llu\n",
                         ep_names[e], codes[c], (unsigned long long)v);
            } else if (v) {
                r |= put(b, "phongd_requests_total{endpoint=\"%s\",code=\"%llu\"} %llu\n",
                         ep_names[e], (unsigned long long)atomic_load(&other_code_seen[e]),
                         (unsigned long long)v);
            }
        }
    }
    return r;
}

/* phongd_request_duration_seconds: the histogram by endpoint. */
static int put_durations(struct body *b, const char *const *ep_names, int nep)
{
    int r = 0;
    r |= put(b, "# HELP phongd_request_duration_seconds Time from the request's headers to "
                 "its response, by endpoint.\n"
                 "# TYPE phongd_request_duration_seconds histogram\n");
    for (int e = 0; e < nep; e++) {
        uint64_t cum = 0;
        for (size_t k = 0; k <= NBUCKET; k++) {
            cum += atomic_load(&hist[e][k]);
            if (k < NBUCKET)
                r |= put(b,
                         "phongd_request_duration_seconds_bucket{endpoint=\"%s\",le=\"%g\"} %llu\n",
                         ep_names[e], buckets[k], (unsigned long long)cum);
            else
                r |= put(b,
                         "phongd_request_duration_seconds_bucket{endpoint=\"%s\",le=\"+Inf\"} "
                         "%llu\n",
                         ep_names[e], (unsigned long long)cum);
        }
        r |= put(b, "phongd_request_duration_seconds_sum{endpoint=\"%s\"} %.6f\n", ep_names[e],
                 (double)atomic_load(&hist_sum_us[e]) / 1e6);
        r |= put(b, "phongd_request_duration_seconds_count{endpoint=\"%s\"} %llu\n",
                 ep_names[e], (unsigned long long)cum);
    }
    return r;
}

char *metrics_render(const char *version, const char *const *ep_names, int nep, size_t *len)
{
    if (nep > NEP) nep = NEP;
    struct body b;
    body_init(&b, (size_t)1 << 20);
    int r = put_requests(&b, ep_names, nep);
    r |= put_durations(&b, ep_names, nep);
    r |= put(&b, "# HELP phongd_pixels_shaded_total Pixels whose rays were traced.\n"
                 "# TYPE phongd_pixels_shaded_total counter\n"
                 "phongd_pixels_shaded_total %llu\n",
             (unsigned long long)atomic_load(&pixels));
    r |= put(&b, "# HELP phongd_deadline_exceeded_total Requests abandoned at the deadline (503).\n"
                 "# TYPE phongd_deadline_exceeded_total counter\n"
                 "phongd_deadline_exceeded_total %llu\n",
             (unsigned long long)atomic_load(&deadline_exceeded));
    r |= put(&b, "# HELP phongd_client_gone_total Requests abandoned because the client closed "
                 "the connection.\n"
                 "# TYPE phongd_client_gone_total counter\n"
                 "phongd_client_gone_total %llu\n",
             (unsigned long long)atomic_load(&client_gone));
    r |= put(&b, "# HELP phongd_slow_clients_total Connections closed for moving fewer than "
                 "--min-rate bytes a second.\n"
                 "# TYPE phongd_slow_clients_total counter\n"
                 "phongd_slow_clients_total{direction=\"upload\"} %llu\n"
                 "phongd_slow_clients_total{direction=\"download\"} %llu\n",
             (unsigned long long)atomic_load(&slow_upload),
             (unsigned long long)atomic_load(&slow_download));
    r |= put(&b, "# HELP phongd_header_timeouts_total Connections answered 408 and closed: "
                 "headers past --header-timeout, or evicted over --max-connections.\n"
                 "# TYPE phongd_header_timeouts_total counter\n"
                 "phongd_header_timeouts_total %llu\n",
             (unsigned long long)atomic_load(&header_timeouts));
    r |= put(&b, "# HELP phongd_auth_throttled_total Requests refused (429) after too many "
                 "401s from their address.\n"
                 "# TYPE phongd_auth_throttled_total counter\n"
                 "phongd_auth_throttled_total %llu\n",
             (unsigned long long)atomic_load(&auth_throttled));
    r |= put(&b, "# HELP phongd_inflight_requests Requests being handled now.\n"
                 "# TYPE phongd_inflight_requests gauge\n"
                 "phongd_inflight_requests %lld\n",
             (long long)atomic_load(&inflight));
    r |= put(&b, "# HELP phongd_cache_hits_total Renders and intensities answered from the "
                 "response cache.\n"
                 "# TYPE phongd_cache_hits_total counter\n"
                 "phongd_cache_hits_total %llu\n",
             (unsigned long long)atomic_load(&cache_hits));
    r |= put(&b, "# HELP phongd_cache_misses_total Renders and intensities the response cache "
                 "did not hold (computed).\n"
                 "# TYPE phongd_cache_misses_total counter\n"
                 "phongd_cache_misses_total %llu\n",
             (unsigned long long)atomic_load(&cache_misses));
    r |= put(&b, "# HELP phongd_cache_bytes Bytes the response cache holds (keys, answers, "
                 "overhead).\n"
                 "# TYPE phongd_cache_bytes gauge\n"
                 "phongd_cache_bytes %llu\n",
             (unsigned long long)atomic_load(&cache_bytes));
    r |= put(&b, "# HELP phongd_build_info The running build.\n"
                 "# TYPE phongd_build_info gauge\n"
                 "phongd_build_info{version=\"%s\"} 1\n",
             version ? version : "unknown");
    if (r) {
        body_free(&b);
        *len = 0;
        return NULL;
    }
    return body_take(&b, len);
}
