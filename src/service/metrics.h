/* metrics.h -- the daemon's counters, and their Prometheus text exposition.
 *
 * Lock-free (C11 atomics): any thread may record at any time. Series:
 *   phongd_requests_total{endpoint,code}          counter
 *   phongd_request_duration_seconds{endpoint}     histogram
 *   phongd_pixels_shaded_total                    counter
 *   phongd_inflight_requests                      gauge
 *   phongd_cache_hits_total                       counter (response cache)
 *   phongd_cache_misses_total                     counter
 *   phongd_cache_bytes                            gauge, bytes the cache holds
 *   phongd_build_info{version}                    gauge, always 1
 * Endpoints are handler.h's (enum handler_endpoint, passed as an int so that
 * this module depends on nothing); an out-of-range one counts as "other".
 */
#ifndef PHONGD_METRICS_H
#define PHONGD_METRICS_H

#include <stddef.h>
#include <stdint.h>

/* One finished request: its endpoint, status code and duration. */
void metrics_request(int endpoint, int status, double seconds);
void metrics_pixels(uint64_t n);
void metrics_inflight_add(int delta);
int64_t metrics_inflight(void);
/* A response-cache lookup (hit or miss), and the cache's size after a put. */
void metrics_cache_lookup(int hit);
void metrics_cache_bytes(uint64_t bytes);

/* Endpoint labels, indexed by endpoint; nendpoints of them (set once at start,
 * before any thread records; the default is handler.h's list). */
void metrics_set_endpoint_names(const char *const *names, int nendpoints);

/* The exposition text (version 0.0.4) as a mem_alloc'd NUL-terminated string
 * with its length in *len, or NULL when out of memory. */
char *metrics_render(const char *version, size_t *len);

/* Resets every counter (tests). */
void metrics_reset(void);

#endif
