/* phong_points.c -- phong_shade_points: the contract's intensities at given
 * points, each number correctly rounded (phong_exact.c computes one point;
 * this file splits the points over threads).
 */
#include "phong.h"
#include "core/phong_exact.h"
#include "core/phong_impl.h"

#include <pthread.h>
#include <string.h>
#include <unistd.h>

/* Large requests are split over the online CPUs (at most 8 threads, at least
 * 32768 points each): a share must be long enough to repay the thread's
 * start-up many times over (bench/RESULTS.md's points section times them). */
#define PHONG__POINT_THREADS 8
#define PHONG__POINTS_PER_THREAD 32768

struct pjob {
    const struct phong__exact *ex;
    const double (*points)[3];
    double (*rgb)[3];
    const struct phong_terms *terms;
    size_t k0, k1;
    const atomic_int *cancel; /* NULL, or checked every PHONG__POINTS_CHECK points */
};

/* points between two looks at the cancellation flag */
#define PHONG__POINTS_CHECK 256

/* points [k0, k1): each point depends on nothing but the scene, so any split
 * over threads gives the same bits */
static void shade_range(const struct pjob *J)
{
    size_t k0 = J->k0, k1 = J->k1;
    for (size_t k = k0; k < k1; k++) {
        if (J->cancel && (k - k0) % PHONG__POINTS_CHECK == 0 &&
            atomic_load_explicit(J->cancel, memory_order_relaxed))
            return;
        double t[4][3];
        phong__exact_point(J->ex, J->points[k], J->rgb[k], J->terms ? t : NULL);
        if (J->terms)
            for (int c = 0; c < 3; c++) {
                if (J->terms->emission) J->terms->emission[k][c] = t[0][c];
                if (J->terms->ambient) J->terms->ambient[k][c] = t[1][c];
                if (J->terms->diffuse) J->terms->diffuse[k][c] = t[2][c];
                if (J->terms->specular) J->terms->specular[k][c] = t[3][c];
            }
    }
}

static void *shade_thread(void *arg)
{
    shade_range(arg);
    return NULL;
}

void phong_shade_points(const struct phong_scene *s, const double (*points)[3], size_t n,
                        double (*rgb)[3], const struct phong_terms *terms)
{
    (void)phong_shade_points_cancellable(s, points, n, rgb, terms, NULL);
}

int phong_shade_points_cancellable(const struct phong_scene *s, const double (*points)[3],
                                   size_t n, double (*rgb)[3], const struct phong_terms *terms,
                                   const atomic_int *cancel)
{
    struct phong__exact ex;
    phong__exact_init(&ex, s);
    struct pjob jobs[PHONG__POINT_THREADS];
    unsigned T = 1;
    if (n >= 2 * PHONG__POINTS_PER_THREAD) {
        long np = sysconf(_SC_NPROCESSORS_ONLN);
        T = np < 1 ? 1 : np > PHONG__POINT_THREADS ? PHONG__POINT_THREADS : (unsigned)np;
        if (T > n / PHONG__POINTS_PER_THREAD) T = (unsigned)(n / PHONG__POINTS_PER_THREAD);
    }
    pthread_t th[PHONG__POINT_THREADS];
    bool started[PHONG__POINT_THREADS] = {false};
    for (unsigned t = 0; t < T; t++) {
        jobs[t] = (struct pjob){&ex, points, rgb, terms, n * t / T, n * (t + 1) / T, cancel};
        /* a thread that cannot start leaves its share to the caller */
        if (t > 0) started[t] = pthread_create(&th[t], NULL, shade_thread, &jobs[t]) == 0;
    }
    shade_range(&jobs[0]);
    for (unsigned t = 1; t < T; t++) {
        if (started[t]) pthread_join(th[t], NULL);
        else shade_range(&jobs[t]);
    }
    return cancel && atomic_load(cancel) ? PHONG_CANCELLED : 0;
}
