/* jobs.c -- a FIFO and the compute threads that empty it (see jobs.h). */
#include "service/jobs.h"

#include <errno.h>
#include <pthread.h>
#include <sys/resource.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>

#include "util/alloc.h"

struct jobs {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    struct jobs_item *head, *tail;
    unsigned waiting;
    bool stopping;
    unsigned n;
    int nice;
    pthread_t *threads;
};

static void *worker(void *arg)
{
    struct jobs *j = arg;
    /* On Linux the nice value is a thread's own: this one only (jobs.h) */
    if (j->nice > 0) {
        errno = 0;
        int cur = getpriority(PRIO_PROCESS, 0);
        if (errno == 0) (void)setpriority(PRIO_PROCESS, 0, cur + j->nice);
    }
    pthread_mutex_lock(&j->mu);
    for (;;) {
        while (!j->head && !j->stopping) pthread_cond_wait(&j->cv, &j->mu);
        struct jobs_item *it = j->head;
        if (!it) break; /* stopping, and nothing left */
        j->head = it->next;
        if (!j->head) j->tail = NULL;
        j->waiting--;
        pthread_mutex_unlock(&j->mu);
        it->run(it->arg);
        pthread_mutex_lock(&j->mu);
    }
    pthread_mutex_unlock(&j->mu);
    return NULL;
}

struct jobs *jobs_start(unsigned nthreads, int nice, char *err, size_t errlen)
{
    struct jobs *j = mem_calloc(1, sizeof *j);
    if (nthreads < 1) nthreads = 1;
    if (j) j->threads = mem_calloc(nthreads, sizeof *j->threads);
    if (!j || !j->threads) {
        if (j) mem_free(j);
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    j->nice = nice;
    pthread_mutex_init(&j->mu, NULL);
    pthread_cond_init(&j->cv, NULL);
    for (unsigned i = 0; i < nthreads; i++) {
        int rc = pthread_create(&j->threads[i], NULL, worker, j);
        if (rc) {
            snprintf(err, errlen, "cannot start a compute thread: %s", strerror(rc));
            jobs_stop(j);
            return NULL;
        }
        j->n++;
    }
    return j;
}

void jobs_submit(struct jobs *j, struct jobs_item *it)
{
    it->next = NULL;
    pthread_mutex_lock(&j->mu);
    if (j->tail) j->tail->next = it;
    else j->head = it;
    j->tail = it;
    j->waiting++;
    pthread_cond_signal(&j->cv);
    pthread_mutex_unlock(&j->mu);
}

unsigned jobs_waiting(struct jobs *j)
{
    pthread_mutex_lock(&j->mu);
    unsigned n = j->waiting;
    pthread_mutex_unlock(&j->mu);
    return n;
}

void jobs_stop(struct jobs *j)
{
    if (!j) return;
    pthread_mutex_lock(&j->mu);
    j->stopping = true;
    pthread_cond_broadcast(&j->cv);
    pthread_mutex_unlock(&j->mu);
    for (unsigned i = 0; i < j->n; i++) pthread_join(j->threads[i], NULL);
    pthread_cond_destroy(&j->cv);
    pthread_mutex_destroy(&j->mu);
    mem_free(j->threads);
    mem_free(j);
}
