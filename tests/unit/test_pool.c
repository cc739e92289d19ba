/* test_pool.c -- src/util/pool.c: every task runs exactly once, on more than
 * one thread when the pool has workers, never on more than `width` threads at
 * once, from many callers at the same time; a NULL pool (what a failed
 * pool_create gives) runs everything on the caller. */
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "util/pool.h"

#define MAXN 4096

struct tally {
    atomic_uint runs[MAXN];
    atomic_int active, max_active;
    pthread_t caller;
    atomic_uint off_caller; /* tasks run by a thread other than the caller */
    unsigned spin;          /* busy work per task, so that workers get a share */
};

static void task(void *arg, unsigned i)
{
    struct tally *t = arg;
    int a = atomic_fetch_add(&t->active, 1) + 1;
    int m = atomic_load(&t->max_active);
    while (a > m && !atomic_compare_exchange_weak(&t->max_active, &m, a)) {
    }
    if (!pthread_equal(pthread_self(), t->caller)) atomic_fetch_add(&t->off_caller, 1);
    volatile unsigned x = 0;
    for (unsigned k = 0; k < t->spin; k++) x += k;
    atomic_fetch_add(&t->runs[i], 1);
    atomic_fetch_sub(&t->active, 1);
}

static void reset(struct tally *t, unsigned spin)
{
    memset(t, 0, sizeof *t);
    t->caller = pthread_self();
    t->spin = spin;
}

/* Every one of n tasks ran exactly once. */
static int each_once(struct tally *t, unsigned n)
{
    for (unsigned i = 0; i < MAXN; i++)
        if (atomic_load(&t->runs[i]) != (i < n ? 1u : 0u)) return 0;
    return 1;
}

struct caller_arg {
    struct pool *p;
    unsigned seed;
    int ok;
};

/* One of several threads calling pool_for at once. */
static void *caller(void *arg)
{
    struct caller_arg *c = arg;
    struct tally *t = malloc(sizeof *t);
    c->ok = t != NULL;
    for (int r = 0; t && r < 100; r++) {
        unsigned n = 1 + (unsigned)rand_r(&c->seed) % 300, width = 1 + (unsigned)rand_r(&c->seed) % 4;
        reset(t, 200);
        pool_for(c->p, n, width, task, t);
        if (!each_once(t, n) || atomic_load(&t->max_active) > (int)width) c->ok = 0;
    }
    free(t);
    return NULL;
}

int main(void)
{
    static struct tally t;

    reset(&t, 0);
    pool_for(NULL, 100, 8, task, &t);
    check(each_once(&t, 100) && atomic_load(&t.off_caller) == 0,
          "a NULL pool runs every task once, on the caller");

    struct pool *p0 = pool_create(0);
    check(p0 != NULL && pool_workers(p0) == 0, "a pool of no workers can be made");
    reset(&t, 0);
    pool_for(p0, 50, 4, task, &t);
    check(each_once(&t, 50) && atomic_load(&t.off_caller) == 0,
          "a pool of no workers runs every task once, on the caller");
    pool_destroy(p0);

    struct pool *p = pool_create(3);
    check(p != NULL && pool_workers(p) == 3, "a pool of three workers starts");
    reset(&t, 0);
    pool_for(p, 0, 4, task, &t);
    check(each_once(&t, 0), "no task: nothing runs");
    for (unsigned n = 1; n <= MAXN; n *= 4) {
        reset(&t, 2000);
        pool_for(p, n, 4, task, &t);
        checkf(each_once(&t, n) && atomic_load(&t.max_active) <= 4,
               "%u tasks on width 4: each once, at most 4 at a time", n);
    }
    /* the workers really work: over a few large calls some task must land off the caller */
    unsigned off = 0;
    for (int r = 0; r < 20 && !off; r++) {
        reset(&t, 20000);
        pool_for(p, 256, 4, task, &t);
        off += atomic_load(&t.off_caller);
    }
    checkf(off > 0, "workers take tasks (%u tasks ran off the calling thread)", off);
    reset(&t, 20000);
    pool_for(p, 256, 1, task, &t);
    check(each_once(&t, 256) && atomic_load(&t.off_caller) == 0 && atomic_load(&t.max_active) == 1,
          "width 1 keeps every task on the caller");
    reset(&t, 20000);
    pool_for(p, 512, 2, task, &t);
    check(each_once(&t, 512) && atomic_load(&t.max_active) <= 2, "width 2: at most two at a time");

    /* many callers at once, more than the pool has workers */
    enum { NC = 6 };
    pthread_t th[NC];
    struct caller_arg ca[NC];
    int started = 1;
    for (int k = 0; k < NC; k++) {
        ca[k] = (struct caller_arg){p, 1234u + (unsigned)k * 7919u, 0};
        if (pthread_create(&th[k], NULL, caller, &ca[k]) != 0) started = 0;
    }
    int all = 1;
    for (int k = 0; k < NC; k++) {
        pthread_join(th[k], NULL);
        all &= ca[k].ok;
    }
    check(started && all, "six callers at once, 600 calls: every task once, width respected");
    pool_destroy(p);

    /* out of memory while creating: NULL, and NULL is usable */
    mem_fail_after(0);
    struct pool *pf = pool_create(2);
    mem_fail_after(-1);
    check(pf == NULL, "pool_create returns NULL when memory runs out");
    reset(&t, 0);
    pool_for(pf, 10, 2, task, &t);
    check(each_once(&t, 10), "and pool_for on that NULL still runs every task");
    pool_destroy(pf);
    return test_report("test_pool");
}
