/* pool.h -- a persistent pool of worker threads and a parallel for over it.
 *
 *   struct pool *p = pool_create(cores - 1);     // the threads start now
 *   pool_for(p, n, n, task, arg);                // task(arg, 0..n-1), then returns
 *   pool_destroy(p);                             // joins the threads
 *
 * Why: a render or a PNG split over the cores should not pay for creating and
 * joining threads on every request (and for the TLB shootdowns of threads
 * that exit); the threads are made once, at start-up, and wait.
 *
 * How it shares: pool_for() posts its tasks and then takes tasks itself, so
 * the calling thread always works, and the call finishes even when every
 * worker is busy with someone else's tasks (then the caller alone does them).
 * Several pool_for() calls may run at once, from any threads; the workers
 * take tasks from the oldest call first. A task must not call pool_for() on
 * the same pool (it would only run it on its own thread; harmless but
 * pointless). Which thread runs which task is unspecified: callers whose
 * output must not depend on the split make each task's output a function of
 * its index alone.
 *
 * Failure: pool_create() returns NULL (nothing started) if a thread cannot
 * be started or memory runs out; pool_for() on a NULL pool runs every task on
 * the calling thread, so a caller may always pass what pool_create() gave.
 */
#ifndef PHONGD_POOL_H
#define PHONGD_POOL_H

struct pool;

/* A pool of nworkers threads (0 is allowed: every pool_for then runs on its
 * caller). Returns NULL on failure. */
struct pool *pool_create(unsigned nworkers);

/* The same, each worker first raising its own nice value by nice (0..19;
 * Linux keeps one per thread, and raising it needs no privilege), so that
 * the workers yield the CPU to the process's other threads when both want
 * it: the daemon's compute threads against its I/O thread. A nice value
 * that cannot be set leaves the worker at its creator's. */
struct pool *pool_create_nice(unsigned nworkers, int nice);

/* Waits for the calls in progress to finish, then stops and joins the
 * threads and frees the pool. NULL is a no-op. */
void pool_destroy(struct pool *p);

/* The number of worker threads (not counting callers); 0 for NULL. */
unsigned pool_workers(const struct pool *p);

/* How many tasks the workers (not the callers) have run since the pool was
 * made: shows that a split really reached them (tests, metrics). */
unsigned long pool_worker_tasks(const struct pool *p);

/* Runs task(arg, i) once for every i in [0, n), on the calling thread and on
 * at most width - 1 workers at a time (width 0 or 1: the caller alone), and
 * returns when every task has returned. The pool-compatible signature is that
 * of phong.h's phong_parallel_for, so the pool can be lent to the core. */
void pool_for(void *pool, unsigned n, unsigned width, void (*task)(void *arg, unsigned i),
              void *arg);

#endif
