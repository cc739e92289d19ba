/* metrics.h -- the daemon's counters, and their Prometheus text exposition.
 *
 * Lock-free (C11 atomics): any thread may record at any time. Series:
 *   phongd_requests_total{endpoint,code}          counter
 *   phongd_request_duration_seconds{endpoint}     histogram
 *   phongd_pixels_shaded_total                    counter
 *   phongd_deadline_exceeded_total                counter
 *   phongd_client_gone_total                      counter
 *   phongd_inflight_requests                      gauge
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
/* A request abandoned at its deadline; one whose client closed the connection. */
void metrics_deadline_exceeded(void);
void metrics_client_gone(void);
void metrics_inflight_add(int delta);
int64_t metrics_inflight(void);

/* Endpoint labels, indexed by endpoint; nendpoints of them (set once at start,
 * before any thread records; the default is handler.h's list). */
void metrics_set_endpoint_names(const char *const *names, int nendpoints);

/* The exposition text (version 0.0.4) as a mem_alloc'd NUL-terminated string
 * with its length in *len, or NULL when out of memory. */
char *metrics_render(const char *version, size_t *len);

/* Resets every counter (tests). */
void metrics_reset(void);

#endif
