/* netguard.h -- what the network side owes nobody: time without progress.
 *
 * One thread watches every open connection of the HTTP layer and closes the
 * ones that hold a socket without moving bytes, and it finishes refusals
 * so that no other thread has to wait for a client:
 *
 *   - headers: a connection whose request line and headers are not all in
 *     within header_timeout seconds of its start (the accept, or the end of
 *     the request before on a kept-alive connection) is answered 408 and
 *     closed (over TLS only closed). Bytes that trickle in do not restart
 *     this clock, as they restart libmicrohttpd's idle timeout.
 *   - idle: a kept-alive connection that has not begun its next request line
 *     within idle_timeout seconds is closed, also when it trickles.
 *   - rate: while a body is uploaded or an answer is sent, every window of
 *     window seconds must move at least min_rate * window bytes; a
 *     connection that does not is closed and counted (metrics.h, slow
 *     clients by direction). The rate is measured per window and not as a
 *     running average, so a client that stalls after a fast start is caught
 *     within two windows.
 *   - linger: a refusal sent while the client may still be sending a body
 *     (413, 401, 503, ...) is followed by a lingering close: the socket
 *     (a dup of the HTTP layer's descriptor) is read and the bytes thrown
 *     away until the client closes, or for NETGUARD_LINGER_S, so that the
 *     kernel does not answer the unread bytes with a reset that would destroy
 *     the refusal in the client's receive buffer. At most max_linger sockets
 *     linger at once; past that a refusal closes at once.
 *   - evict: when the connections are over --max-connections, the oldest
 *     ones that have been reading their headers for half a second or more are
 *     answered 408 and closed (on each new connection, netguard_evict, and
 *     on each round of the guard, until the count is back), so that a
 *     flood of slow headers (slowloris) leaves room for the requests that
 *     arrive whole, probes among them.
 *
 *   struct netguard *g = netguard_start(&cfg, err, sizeof err);
 *   netguard_add(g, &conn, fd, tls);            // on accept (the I/O thread)
 *   netguard_phase(g, &conn, NETGUARD_BODY);    // as the request moves on
 *   netguard_bytes(&conn, n);                   // bytes read or handed to the socket
 *   netguard_remove(g, &conn);                  // before the socket is closed
 *   netguard_linger(g, dup(fd), NULL, 0);       // after a refusal with a body unread
 *   netguard_stop(g);
 *
 * A phase change that races with the guard closing the connection loses:
 * netguard_phase returns false and the caller drops the request (the guard
 * has already answered or shut the socket down). Closing is a shutdown(2)
 * of the socket: libmicrohttpd sees the end of the stream on its own thread
 * and frees the connection the usual way.
 */
#ifndef PHONGD_NETGUARD_H
#define PHONGD_NETGUARD_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* How long a refused connection is drained before it is closed. */
#define NETGUARD_LINGER_S 2.0
/* How often the guard looks at the connections. */
#define NETGUARD_PERIOD_MS 100

enum netguard_phase {
    NETGUARD_HEADERS, /* request line and headers arriving: header_timeout */
    NETGUARD_BODY,    /* a body arriving: min_rate (upload) */
    NETGUARD_WORK,    /* complete, waiting for or on a compute thread: the deadline's */
    NETGUARD_SEND,    /* an answer being sent: min_rate (download) */
    NETGUARD_IDLE,    /* between requests: idle_timeout */
    NETGUARD_CLOSED   /* the guard closed it */
};

struct netguard_config {
    double header_timeout; /* seconds, 0 = none */
    double idle_timeout;   /* seconds, 0 = none */
    uint64_t min_rate;     /* bytes a second, 0 = none */
    double window;         /* seconds over which min_rate is measured (> 0) */
    unsigned max_linger;   /* sockets draining at once */
    unsigned max_conns;    /* --max-connections: above it the oldest slow headers go */
};

/* One connection; embedded in the caller's state, which outlives it in the
 * guard (netguard_remove before the memory goes). */
struct netguard_conn {
    atomic_int phase;
    atomic_uint_fast64_t bytes; /* moved in the current window */
    /* the guard's own, under its lock */
    int fd;
    bool tls;
    double since;        /* the phase began */
    double window_start;
    struct netguard_conn *prev, *next;
};

struct netguard;

/* Starts the guard's thread. NULL with err on failure. */
struct netguard *netguard_start(const struct netguard_config *cfg, char *err, size_t errlen);

/* Watches a new connection (phase HEADERS from now). */
void netguard_add(struct netguard *g, struct netguard_conn *c, int fd, bool tls);

/* Stops watching c (idempotent on a connection never added: c->fd < 0). */
void netguard_remove(struct netguard *g, struct netguard_conn *c);

/* Moves c to phase p, starting its clocks again. False if the guard has
 * closed c (then nothing changes). */
bool netguard_phase(struct netguard *g, struct netguard_conn *c, enum netguard_phase p);

/* n more bytes moved in c's current phase (any thread, lock-free). */
void netguard_bytes(struct netguard_conn *c, size_t n);

/* Over --max-connections: closes the oldest connection still in HEADERS
 * for at least min_age seconds with a 408. Returns whether one was found. */
bool netguard_evict(struct netguard *g, double min_age);

/* Takes fd (a descriptor of its own for a connection's socket): writes the
 * n bytes of pending first (then shuts the write side; with n == 0 the
 * writer is someone else and the write side is left alone), then reads and
 * discards until the peer closes or NETGUARD_LINGER_S pass, then closes fd.
 * Over max_linger, fd is closed at once. */
void netguard_linger(struct netguard *g, int fd, const char *pending, size_t n);

/* Closes every lingering socket, stops the thread, frees g (no connection may
 * still be added). NULL is a no-op. */
void netguard_stop(struct netguard *g);

#endif
