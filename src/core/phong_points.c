/* phong_points.c -- phong_shade_points: the contract's intensities at given
 * points, each number correctly rounded (phong_exact.c computes one point;
 * a caller splits a large set of points over threads, src/output/pipeline.c).
 */
#include "phong.h"
#include "core/phong_exact.h"

#include <stdatomic.h>
#include <stddef.h>

struct pjob {
    const struct phong__exact *ex;
    const double (*points)[3];
    double (*rgb)[3];
    const struct phong_terms *terms;
    size_t k0, k1;
    const atomic_int *cancel; /* NULL, or checked every PHONG__POINTS_CHECK points */
};

/* points between two looks at the cancellation flag: a point with 64
 * lights that needs the pairs' try costs tens of microseconds, so a few
 * points keep a set flag seen within a millisecond (the look is one
 * relaxed load) */
#define PHONG__POINTS_CHECK 8

/* point k's terms from t into the caller's arrays */
static void store_terms(const struct pjob *J, size_t k, double t[4][3])
{
    for (int c = 0; c < 3; c++) {
        if (J->terms->emission) J->terms->emission[k][c] = t[0][c];
        if (J->terms->ambient) J->terms->ambient[k][c] = t[1][c];
        if (J->terms->diffuse) J->terms->diffuse[k][c] = t[2][c];
        if (J->terms->specular) J->terms->specular[k][c] = t[3][c];
    }
}

/* points [k0, k1), four at a time (phong__exact_point4 runs the first try
 * on four points at once where it can) and the rest one by one: each
 * point depends on nothing but the scene, so any split over threads or
 * groups gives the same bits */
static void shade_range(const struct pjob *J)
{
    size_t k0 = J->k0, k1 = J->k1;
    for (size_t k = k0; k < k1;) {
        if (J->cancel && (k - k0) % PHONG__POINTS_CHECK == 0 &&
            atomic_load_explicit(J->cancel, memory_order_relaxed))
            return;
        if (k1 - k >= 4) {
            double t[4][4][3];
            phong__exact_point4(J->ex, &J->points[k], &J->rgb[k], J->terms ? t : NULL);
            if (J->terms)
                for (int i = 0; i < 4; i++)
                    store_terms(J, k + (size_t)i, t[i]);
            k += 4;
        } else {
            double t[4][3];
            phong__exact_point(J->ex, J->points[k], J->rgb[k], J->terms ? t : NULL);
            if (J->terms) store_terms(J, k, t);
            k++;
        }
    }
}

/* The points [0, n) on the calling thread: a caller splits a large set
 * over threads (src/output/pipeline.c), as each point depends on nothing
 * but the scene. */
enum phong_result phong_shade_points(const struct phong_scene *s, const double (*points)[3], size_t n,
                                     double (*rgb)[3], const struct phong_terms *terms,
                                     const atomic_int *cancel)
{
    struct phong__exact ex;
    phong__exact_init(&ex, s);
    struct pjob job = {&ex, points, rgb, terms, 0, n, cancel};
    shade_range(&job);
    return cancel && atomic_load(cancel) ? PHONG_CANCELLED : PHONG_OK;
}
