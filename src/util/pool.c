/* pool.c -- persistent worker threads and a parallel for (see pool.h).
 *
 * One mutex guards the queue of calls in progress; the tasks of a call are
 * handed out by an atomic counter, so taking a task costs no lock. A call
 * lives on its caller's stack: the caller unlinks it when no task is left to
 * take, then waits until every worker that joined it has left, and only then
 * returns (after that no worker can see it).
 *
 * Where a worker starts: the scheduler puts a new thread on the CPU of the
 * thread that made it and moves it to an idle CPU only at its next load
 * balance, which on a virtual machine is milliseconds later: a pool made for
 * one render (the one-shot's) then rendered on one core for most of it. So a
 * worker is started on the CPUs other than its creator's, and as its first
 * act lets itself run anywhere it may again.
 */
#define _GNU_SOURCE /* pthread_attr_setaffinity_np, sched_getcpu */
#include "util/pool.h"

#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <sys/resource.h>

#include "util/alloc.h"

struct pool_call {
    void (*task)(void *arg, unsigned i);
    void *arg;
    unsigned n;              /* tasks 0 .. n-1 */
    unsigned max_helpers;    /* workers allowed on it at once: width - 1 */
    atomic_uint next;        /* the next task to hand out */
    unsigned helpers;        /* workers on it now (under the pool's mutex) */
    struct pool_call *qnext; /* the queue, oldest first */
};

struct pool {
    pthread_mutex_t mu;
    pthread_cond_t work;     /* a call was queued, or stop */
    pthread_cond_t left;     /* a worker left a call */
    struct pool_call *head, *tail;
    bool stop;
    unsigned nworkers;
    int nice;                /* added to each worker's nice value (pool_create_nice) */
    pthread_t *threads;
    atomic_ulong worker_tasks; /* tasks run by the workers */
    cpu_set_t allowed;       /* the CPUs the process may run on */
    bool have_allowed;
};

/* Takes and runs the call's tasks until none is left; returns how many it ran. */
static unsigned long run_tasks(struct pool_call *c)
{
    unsigned long ran = 0;
    for (;;) {
        unsigned i = atomic_fetch_add_explicit(&c->next, 1, memory_order_relaxed);
        if (i >= c->n) return ran;
        c->task(c->arg, i);
        ran++;
    }
}

/* The oldest call that has a task left and room for one more worker. */
static struct pool_call *pick(struct pool *p)
{
    for (struct pool_call *c = p->head; c; c = c->qnext)
        if (c->helpers < c->max_helpers &&
            atomic_load_explicit(&c->next, memory_order_relaxed) < c->n)
            return c;
    return NULL;
}

/* Raises the calling thread's nice value by n (Linux: the thread's own). */
static void lower_priority(int n)
{
    if (n <= 0) return;
    errno = 0;
    int cur = getpriority(PRIO_PROCESS, 0);
    if (errno == 0) (void)setpriority(PRIO_PROCESS, 0, cur + n);
}

static void *worker(void *arg)
{
    struct pool *p = arg;
    lower_priority(p->nice);
    /* started away from the creator's CPU (pool_create): from now on anywhere */
    if (p->have_allowed) pthread_setaffinity_np(pthread_self(), sizeof p->allowed, &p->allowed);
    pthread_mutex_lock(&p->mu);
    for (;;) {
        struct pool_call *c = NULL;
        while (!p->stop && !(c = pick(p))) pthread_cond_wait(&p->work, &p->mu);
        if (p->stop) break;
        c->helpers++;
        pthread_mutex_unlock(&p->mu);
        atomic_fetch_add_explicit(&p->worker_tasks, run_tasks(c), memory_order_relaxed);
        pthread_mutex_lock(&p->mu);
        if (--c->helpers == 0) pthread_cond_broadcast(&p->left);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

struct pool *pool_create(unsigned nworkers)
{
    return pool_create_nice(nworkers, 0);
}

struct pool *pool_create_nice(unsigned nworkers, int nice)
{
    struct pool *p = mem_calloc(1, sizeof *p);
    if (!p) return NULL;
    p->nice = nice;
    if (nworkers && !(p->threads = mem_calloc(nworkers, sizeof *p->threads))) {
        mem_free(p);
        return NULL;
    }
    atomic_init(&p->worker_tasks, 0);
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->work, NULL);
    pthread_cond_init(&p->left, NULL);
    /* the workers start on the CPUs other than this thread's (see the top) */
    pthread_attr_t attr;
    bool hint = false;
    if (nworkers && pthread_attr_init(&attr) == 0) {
        hint = true;
        p->have_allowed = sched_getaffinity(0, sizeof p->allowed, &p->allowed) == 0;
        cpu_set_t others = p->allowed;
        int me = sched_getcpu();
        if (p->have_allowed && me >= 0 && me < CPU_SETSIZE && CPU_COUNT(&others) > 1) {
            CPU_CLR(me, &others);
            pthread_attr_setaffinity_np(&attr, sizeof others, &others);
        }
    }
    int rc = 0;
    for (unsigned t = 0; t < nworkers && rc == 0; t++) {
        rc = pthread_create(&p->threads[t], hint ? &attr : NULL, worker, p);
        if (rc == 0) p->nworkers = t + 1;
    }
    if (hint) pthread_attr_destroy(&attr);
    if (rc != 0) {
        pool_destroy(p);
        return NULL;
    }
    return p;
}

void pool_destroy(struct pool *p)
{
    if (!p) return;
    pthread_mutex_lock(&p->mu);
    /* calls in progress finish first: their callers are still inside pool_for */
    while (p->head) pthread_cond_wait(&p->left, &p->mu);
    p->stop = true;
    pthread_cond_broadcast(&p->work);
    pthread_mutex_unlock(&p->mu);
    for (unsigned t = 0; t < p->nworkers; t++) pthread_join(p->threads[t], NULL);
    pthread_cond_destroy(&p->left);
    pthread_cond_destroy(&p->work);
    pthread_mutex_destroy(&p->mu);
    mem_free(p->threads);
    mem_free(p);
}

unsigned pool_workers(const struct pool *p) { return p ? p->nworkers : 0; }

unsigned long pool_worker_tasks(const struct pool *p)
{
    return p ? atomic_load_explicit(&((struct pool *)(uintptr_t)p)->worker_tasks, memory_order_relaxed)
             : 0;
}

void pool_for(void *pool, unsigned n, unsigned width, void (*task)(void *arg, unsigned i), void *arg)
{
    struct pool *p = pool;
    if (n == 0) return;
    if (!p || p->nworkers == 0 || width <= 1 || n == 1) {
        for (unsigned i = 0; i < n; i++) task(arg, i);
        return;
    }
    struct pool_call c = {.task = task, .arg = arg, .n = n, .max_helpers = width - 1};
    atomic_init(&c.next, 0);
    pthread_mutex_lock(&p->mu);
    if (p->tail) p->tail->qnext = &c;
    else p->head = &c;
    p->tail = &c;
    /* wake only as many workers as can help */
    unsigned wake = c.max_helpers < n - 1 ? c.max_helpers : n - 1;
    if (wake >= p->nworkers) pthread_cond_broadcast(&p->work);
    else
        for (unsigned k = 0; k < wake; k++) pthread_cond_signal(&p->work);
    pthread_mutex_unlock(&p->mu);

    run_tasks(&c);

    pthread_mutex_lock(&p->mu);
    struct pool_call **pp = &p->head, *prev = NULL;
    while (*pp != &c) {
        prev = *pp;
        pp = &(*pp)->qnext;
    }
    *pp = c.qnext;
    if (p->tail == &c) p->tail = prev;
    while (c.helpers) pthread_cond_wait(&p->left, &p->mu);
    /* pool_destroy may be waiting for the queue to empty */
    if (!p->head) pthread_cond_broadcast(&p->left);
    pthread_mutex_unlock(&p->mu);
}
