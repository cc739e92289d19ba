/* http.h -- the libmicrohttpd glue: sockets in, handler.h's responses out.
 *
 *   struct http_server *s = http_start(&cfg, err, sizeof err);  // serving
 *   printf("... http://127.0.0.1:%u\n", http_port(s));
 *   ... wait for SIGTERM ...
 *   http_drain(s, 30);   // /readyz 503, stop accepting, finish in-flight
 *   http_stop(s);        // frees everything
 *
 * MHD runs its own threads (an epoll thread pool of cfg->threads). The
 * access handler follows MHD's three-phase idiom: decide what the headers
 * allow (404/405/415, 413 from Content-Length, 503 over --max-inflight or
 * --max-connections), accumulate the body in a bounded struct body (413 the
 * moment it passes --max-body, the rest unread), then answer through
 * handler_handle(); the request's state is freed in NOTIFY_COMPLETED.
 */
#ifndef PHONGD_HTTP_H
#define PHONGD_HTTP_H

#include <stddef.h>

#include "service/config.h"

struct http_server;

/* Starts serving; cfg is copied. Returns NULL with a message in err if the
 * address cannot be parsed or bound, or a file it names (tokens,
 * certificate, key) cannot be read or is not valid; errno is then EINVAL
 * when the configuration is at fault (exit status 2), else the bind's. */
struct http_server *http_start(const struct config *cfg, char *err, size_t errlen);

/* The port actually bound (the picked one when cfg->port was 0). */
unsigned http_port(const struct http_server *s);

/* Graceful shutdown, first half: /readyz answers 503 and every response
 * carries Connection: close; connections already waiting to be accepted are
 * still taken (for at most 1 s), then the listening socket is closed
 * (later clients are refused) and the call waits until no request is in flight, at most
 * max_seconds in all. */
void http_drain(struct http_server *s, unsigned max_seconds);

/* SIGHUP: reads --auth-token-file again (the old tokens stay on failure,
 * -1 with err). Returns the number of tokens, 0 without a token file. */
int http_reload(struct http_server *s, char *err, size_t errlen);

/* Stops the daemon (closing every connection) and frees s. NULL is a no-op. */
void http_stop(struct http_server *s);

#endif
