/* jobs.h -- the compute threads: complete requests in, answers out.
 *
 *   struct jobs *j = jobs_start(threads, err, sizeof err);
 *   struct jobs_item it = {.run = work, .arg = req};
 *   jobs_submit(j, &it);     // work(req) runs on a compute thread, in order of submission
 *   jobs_stop(j);            // runs what is queued, then joins the threads
 *
 * Why: the HTTP layer's one I/O thread (http.h) reads, writes and answers
 * probes; nothing on it may wait for a render. A request whose body is
 * complete is handed here, and the compute thread that runs it resumes the
 * connection when the answer is made. The queue is unbounded in itself:
 * the HTTP layer bounds it by --max-inflight before it submits.
 *
 * Priority: each compute thread lowers its own scheduling priority by
 * JOBS_NICE (Linux keeps a nice value per thread), so that when the cores
 * are all rendering, the I/O thread, which needs microseconds at a time,
 * still runs as soon as a socket is ready: a probe is not made to wait for
 * a time slice of a render. Inside a container the nice value weighs the
 * process's own threads against each other only.
 *
 * Ownership: an item is the caller's; it must stay valid until its run()
 * has returned (run may free it). Threads: jobs_submit may be called from
 * any thread; jobs_stop from one, once.
 */
#ifndef PHONGD_JOBS_H
#define PHONGD_JOBS_H

#include <stddef.h>

#define JOBS_NICE 5

struct jobs_item {
    void (*run)(void *arg);
    void *arg;
    struct jobs_item *next; /* the queue's own */
};

struct jobs;

/* nthreads compute threads (at least 1). NULL with err on failure. */
struct jobs *jobs_start(unsigned nthreads, char *err, size_t errlen);

/* Queues it; a free thread runs it->run(it->arg) as soon as it is first in line. */
void jobs_submit(struct jobs *j, struct jobs_item *it);

/* Items waiting for a thread (not those being run): for /metrics and tests. */
unsigned jobs_waiting(struct jobs *j);

/* Runs every queued item, stops and joins the threads, frees j. NULL is a no-op. */
void jobs_stop(struct jobs *j);

#endif
