/* metrics.h -- the daemon's counters, and their Prometheus text exposition.
 *
 * Lock-free (C11 atomics): any thread may record at any time. Series:
 *   phongd_requests_total{endpoint,code}          counter
 *   phongd_request_duration_seconds{endpoint}     histogram
 *   phongd_pixels_shaded_total                    counter
 *   phongd_deadline_exceeded_total                counter
 *   phongd_client_gone_total                      counter
 *   phongd_slow_clients_total{direction}          counter (--min-rate; upload, download)
 *   phongd_header_timeouts_total                  counter (408: --header-timeout, evictions)
 *   phongd_auth_throttled_total                   counter (429 after repeated 401s)
 *   phongd_inflight_requests                      gauge
 *   phongd_cache_hits_total                       counter (response cache)
 *   phongd_cache_misses_total                     counter
 *   phongd_cache_bytes                            gauge, bytes the cache holds
 *   phongd_build_info{version}                    gauge, always 1
 * Endpoints are handler.h's (enum handler_endpoint, passed as an int so that
 * this module depends on nothing), their labels given by the caller of
 * metrics_render (handler.c's route table).
 */
#ifndef PHONGD_METRICS_H
#define PHONGD_METRICS_H

#include <stddef.h>
#include <stdint.h>

/* Endpoints counted: 0 .. METRICS_MAX_ENDPOINTS - 1. */
#define METRICS_MAX_ENDPOINTS 16

/* One finished request: its endpoint, status code and duration (an endpoint
 * out of range is not counted). */
void metrics_request(int endpoint, int status, double seconds);
void metrics_pixels(uint64_t n);
/* A request abandoned at its deadline; one whose client closed the connection. */
void metrics_deadline_exceeded(void);
void metrics_client_gone(void);
/* A connection closed below --min-rate (upload != 0: while its body arrived). */
void metrics_slow_client(int upload);
/* A connection answered 408 (headers too slow, or evicted). */
void metrics_header_timeout(void);
/* A request refused with 429 after repeated 401s from its address. */
void metrics_auth_throttled(void);
void metrics_inflight_add(int delta);
int64_t metrics_inflight(void);
/* A response-cache lookup (hit or miss), and the cache's size after a put. */
void metrics_cache_lookup(int hit);
void metrics_cache_bytes(uint64_t bytes);

/* The exposition text (version 0.0.4) as a mem_alloc'd NUL-terminated string
 * with its length in *len, or NULL when out of memory. The endpoints 0 ..
 * nep - 1 are shown, endpoint e with the label ep_names[e]. */
char *metrics_render(const char *version, const char *const *ep_names, int nep, size_t *len);

/* Resets every counter (tests). */
void metrics_reset(void);

#endif
