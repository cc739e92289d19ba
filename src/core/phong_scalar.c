/* phong_scalar.c -- the DOUBLE path's scalar loop: phong__trace_double per
 * sample, phong__finish_pixel per pixel. The definition the batched kernel
 * (phong_dbatch.c) must reproduce byte for byte, and the kernel for what the
 * batch does not take (phong__dbatch_ok: more lights than the precomputed
 * table, absurd radii).
 */
#include "phong.h"
#include "core/phong_kernels.h"

/* The scalar DOUBLE loop: one phong__trace_double per sample. */
uint64_t phong__render_row_scalar(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row)
{
    const struct phong_image *im = &x->s->image;
    uint32_t rx = im->region[0], k = im->samples;
    uint64_t shaded = 0;
    enum phong__clamp clamp = o->linear ? PHONG__UNCLAMPED : PHONG__CLAMPED;
    for (uint32_t i = c0; i < c1; i++) {
        double sum[3] = {0, 0, 0};
        unsigned nhit = 0;
        for (uint32_t q = 0; q < k; q++) {
            double Y = phong__Y(x, j, q);
            for (uint32_t p = 0; p < k; p++) {
                double c[3];
                if (phong__trace_double(x, phong__X(x, i, p), Y, c, clamp)) {
                    nhit++;
                    sum[0] += c[0];
                    sum[1] += c[1];
                    sum[2] += c[2];
                }
            }
        }
        phong__finish_pixel(o, row, i - rx, sum, nhit);
        shaded++;
    }
    return shaded;
}
