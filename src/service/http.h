/* http.h -- the libmicrohttpd glue: sockets in, handler.h's responses out.
 *
 *   struct http_server *s = http_start(&cfg, err, sizeof err);  // serving
 *   printf("... http://127.0.0.1:%u\n", http_port(s));
 *   ... wait for SIGTERM ...
 *   http_drain(s, 30);   // /readyz 503, stop accepting, finish in-flight
 *   http_stop(s);        // frees everything
 *
 * THREADS: I/O and compute never share a thread or a slot.
 *
 *   - One I/O thread (libmicrohttpd's internal polling thread, epoll) owns
 *     every socket: it accepts, reads request lines, headers and bodies,
 *     writes answers, and answers on the spot everything that costs
 *     microseconds: /healthz, /readyz, /metrics, the document, the
 *     playground, CORS preflights, and every refusal (401, 404, 405, 413,
 *     414, 415, 429, 503). So a probe never waits behind a render.
 *   - --threads compute threads (jobs.h) take render and intensities
 *     requests whose body is complete: the I/O thread suspends the
 *     connection (MHD_suspend_connection), queues the request, and the
 *     compute thread resumes it (MHD_resume_connection) with the answer,
 *     which the I/O thread then sends.
 *   - The connection guard's thread (netguard.h) closes connections that
 *     hold a socket without moving bytes (--header-timeout with 408,
 *     --timeout, --min-rate over --min-rate-window) and drains refused
 *     bodies (a lingering close), so a refusal costs no thread at all.
 *   - The watchdog (watchdog.h) cancels the work of a request at its
 *     deadline or when its client leaves.
 *
 * SLOTS: a request takes a compute slot (--max-inflight) once its whole body
 * has arrived, and gives it back when the answer is made, before it is sent:
 * a slow upload or a slow reader costs its socket and its bytes, never a
 * slot. The bytes of the bodies held at once (arriving, queued, worked on)
 * are bounded by --max-body-memory: a Content-Length is charged in full when
 * the headers arrive, a chunked body as it grows; past the bound, 503.
 * Answers over HTTP_SEND_BLOCK go out a block at a time (each block counts
 * for --min-rate); the bytes of those not yet sent are bounded by
 * --max-answer-memory, past which new work is 503.
 *
 * STREAMS: a large intensities answer (a POST body of HTTP_STREAM_MIN_BODY
 * or more, HTTP/1.1) is never whole in memory. The compute thread makes its
 * first HTTP_STREAM_QUEUE blocks (output/pipeline.h) holding the slot and
 * under the deadline, then gives the slot back; the I/O thread sends them
 * chunked (the length is known only at the end), and when the queue is half
 * empty a job on a compute thread prints the next blocks into it and
 * returns. Printing after the first blocks takes no slot (it is paced by
 * the client, a few blocks at a time, and --min-rate closes a client too
 * slow for it); no thread ever waits for a client. While the queue is empty
 * the connection is suspended and the guard counts the wait as the
 * server's. What a stream holds (its points, the pipeline, the queue)
 * counts in --max-answer-memory until the response is freed. A failure
 * after the first byte (stopping, out of memory) closes the connection
 * without the final chunk; before it, the answer is the whole answer's
 * problem. A streamed answer is not put in the response cache, and its
 * Server-Timing says the time to the first blocks (first;dur) instead of
 * the shading and encoding of the whole. The
 * deadline (--deadline) counts from the request line's arrival, so the time
 * a request waits in the queue counts.
 *
 * BODIES: only a POST to /v1/render or /v1/intensities reads a body; any
 * other request that announces one gets 413 before a byte of it is read
 * (and the connection closes after a lingering drain). 413 for a declared
 * length over --max-body the same way; a chunked body past it as it arrives.
 *
 * TOKENS: with --auth-token-file, every answer says Vary: Authorization, and
 * the cacheable GET answers Cache-Control: private (api/CHOICES.md). OPTIONS
 * is open (a browser sends no token with a preflight). After
 * --auth-fail-limit 401s in a minute from one address, its requests get 429
 * for the rest of that minute (auth.h).
 *
 * TLS: GnuTLS through MHD, with HTTP_TLS_PRIORITIES unless --tls-priorities;
 * a key file readable by group or others is refused at start.
 */
#ifndef PHONGD_HTTP_H
#define PHONGD_HTTP_H

#include <stddef.h>

#include "service/config.h"

struct http_server;

/* Mozilla's "intermediate" profile as a GnuTLS priority string: TLS 1.2 and
 * 1.3 only; in 1.2 only ECDHE and DHE key exchange (forward secrecy) with
 * AES-GCM or ChaCha20-Poly1305 (AEAD); the server's order wins. */
#define HTTP_TLS_PRIORITIES                                                                  \
    "SECURE128:-VERS-ALL:+VERS-TLS1.3:+VERS-TLS1.2:-KX-ALL:+ECDHE-ECDSA:+ECDHE-RSA:+DHE-RSA:" \
    "-CIPHER-ALL:+AES-128-GCM:+AES-256-GCM:+CHACHA20-POLY1305:-MAC-ALL:+AEAD:"               \
    "%SERVER_PRECEDENCE"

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
 * max_seconds in all (--drain-timeout; 0 = as long as they take). Past it,
 * every request still being worked on or queued is cancelled (nobody will be
 * sent its answer: http_stop closes the connections) and the number of them
 * is returned; 0 when everything was answered. */
int http_drain(struct http_server *s, unsigned max_seconds);

/* SIGHUP: reads --auth-token-file again (the old tokens stay on failure,
 * -1 with err). Returns the number of tokens, 0 without a token file. */
int http_reload(struct http_server *s, char *err, size_t errlen);

/* Stops the daemon (closing every connection) and frees s. NULL is a no-op. */
void http_stop(struct http_server *s);

#endif
