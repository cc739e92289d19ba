/* jobs.h -- the compute threads: complete requests in, answers out.
 *
 *   struct jobs *j = jobs_start(threads, nice, err, sizeof err);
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
 * Priority: each compute thread raises its own nice value by the nice
 * given (--compute-nice; Linux keeps a nice value per thread, and raising
 * it needs no privilege), as the render pool's workers do (util/pool.h,
 * pool_create_nice), so that when the cores are all rendering, the I/O
 * thread, which needs microseconds at a time, wins the CPU as soon as a
 * socket is ready: a probe does not wait for a render's time slice.
 * Between processes, the nice value also lets other programs on the host
 * go first; inside a cgroup (a container, a systemd unit) the CPU is
 * shared between cgroups by their weights, and the nice value orders the
 * unit's own threads.
 *
 * Ownership: an item is the caller's; it must stay valid until its run()
 * has returned (run may free it). Threads: jobs_submit may be called from
 * any thread; jobs_stop from one, once.
 */
#ifndef PHONGD_JOBS_H
#define PHONGD_JOBS_H

#include <stddef.h>

struct jobs_item {
    void (*run)(void *arg);
    void *arg;
    struct jobs_item *next; /* the queue's own */
};

struct jobs;

/* nthreads compute threads (at least 1), each with its nice value raised
 * by nice (0..19; one that cannot be set is left as it is). NULL with err
 * on failure. */
struct jobs *jobs_start(unsigned nthreads, int nice, char *err, size_t errlen);

/* Queues it; a free thread runs it->run(it->arg) as soon as it is first in line. */
void jobs_submit(struct jobs *j, struct jobs_item *it);

/* Items waiting for a thread (not those being run): for /metrics and tests. */
unsigned jobs_waiting(struct jobs *j);

/* Runs every queued item, stops and joins the threads, frees j. NULL is a no-op. */
void jobs_stop(struct jobs *j);

#endif
