/* watchdog.h -- one thread that cancels the renders nobody waits for any more.
 *
 * libmicrohttpd runs the request handler in its own thread and cannot tell
 * it, while it renders, that the deadline has passed or that the client has
 * gone. The watchdog can: every request being worked on is an entry with its
 * socket, its deadline and a cancellation flag that the core reads (the
 * pipeline's job.cancel, output/pipeline.h); the watchdog thread polls the sockets for a
 * hang-up (POLLRDHUP: the peer closed its side) every WATCHDOG_PERIOD_MS and
 * sets the flag of an entry whose client has gone or whose deadline has
 * passed. The core then stops within a few milliseconds.
 *
 *   struct watchdog *w = watchdog_start(err, sizeof err);
 *   struct watchdog_entry e;
 *   watchdog_add(w, &e, fd, deadline_at);     // CLOCK_MONOTONIC seconds, 0 = none
 *   handle(..., &e.flag);                     // the core reads e.flag
 *   int why = watchdog_remove(w, &e);         // 0, WATCHDOG_DEADLINE or WATCHDOG_GONE
 *   watchdog_stop(w);
 *
 * Threads: add and remove may be called from any thread; an entry is
 * removed before its memory is reused. The watchdog never touches an entry
 * that has been removed, nor a socket once its entry is removed.
 */
#ifndef PHONGD_WATCHDOG_H
#define PHONGD_WATCHDOG_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

/* How often the sockets are looked at, and the deadlines checked. */
#define WATCHDOG_PERIOD_MS 2
/* After the last entry leaves, the thread keeps its period this long before
 * it sleeps until the next add (watchdog.c says why). */
#define WATCHDOG_LINGER_S 0.1

/* Why a flag was set (its value). */
#define WATCHDOG_DEADLINE 1 /* the deadline passed */
#define WATCHDOG_GONE     2 /* the client closed the connection */
#define WATCHDOG_STOPPING 3 /* the server stops: watchdog_cancel_all */

struct watchdog_entry {
    atomic_int flag;  /* 0, or why: read by the core, set by the watchdog */
    /* the watchdog's own */
    int fd;
    double deadline;
    struct watchdog_entry *prev, *next;
    uint64_t snap;    /* the poll round that holds this entry's fd */
    unsigned slot;    /* its index in that round's array */
};

struct watchdog;

/* Starts the thread. Returns NULL with a message in err on failure. */
struct watchdog *watchdog_start(char *err, size_t errlen);

/* Once nothing has been watched for after_s seconds (after_s > 0), fn(arg)
 * runs on the watchdog's thread, once in each such idle spell: the daemon
 * returns its free memory to the kernel there (--release-idle). */
void watchdog_on_idle(struct watchdog *w, double after_s, void (*fn)(void *), void *arg);

/* Watches e: the socket fd (-1: none) and the deadline (CLOCK_MONOTONIC
 * seconds; 0: none). e->flag starts at 0. */
void watchdog_add(struct watchdog *w, struct watchdog_entry *e, int fd, double deadline);

/* Stops watching e; returns its flag (0 if it was never set). */
int watchdog_remove(struct watchdog *w, struct watchdog_entry *e);

/* Sets every entry's flag to why, and the flag of every entry added from
 * now on: the server stops, and nobody will be sent what is still being
 * worked on or waits in the queue (http_drain, at --drain-timeout). */
void watchdog_cancel_all(struct watchdog *w, int why);

/* CLOCK_MONOTONIC in seconds, the clock of the deadlines. */
double watchdog_now(void);

/* Stops the thread and frees w (no entry may be left). NULL is a no-op. */
void watchdog_stop(struct watchdog *w);

#endif
