/* phong_test.h -- the core's test-only entry points, for tests/unit/test_phong.c.
 *
 * Not in the product: these are defined by tests/unit/core_hooks.c, which
 * includes the kernels' sources (phong_float.c, phong_dbatch.c) to reach
 * their static batch functions, and which test_phong links instead of the
 * kernels' own objects (mk/core.mk; the same flags). The render switches the
 * tests need (no culling, the scalar DOUBLE loop, the smallest chunks) are
 * arguments of phong__render_rows_with (phong_dispatch.h), not flags. */
#ifndef PHONGD_PHONG_TEST_H
#define PHONGD_PHONG_TEST_H

#include "core/phong_dispatch.h"
#include "core/phong_float.h"
#include "core/phong_kernels.h"

/* (1 - omx)^n as the float kernel computes it: by binary powering (integer n
 * in [1, 2^20]) or by the polynomial log and exp (any n >= 1). */
float phong__test_pow_float(float omx, double n);
/* The batched DOUBLE kernel's 16-bit linear codes of v[0..n) (phong_quantize's). */
void phong__test_quant16(const double *v, uint32_t *q, int n);
/* The batched DOUBLE kernel's hits and clamped colours of n <= 64 samples at
 * the screen offsets (X[m], Y), whatever phong__dbatch_ok says (not for a
 * scene with more lights than the table: the kernel shades only those). */
void phong__test_dbatch_trace(const struct phong__ctx *x, const double *X, int n, double Y, int *hit,
                              double (*rgb)[3]);
/* The same for np pixels of row j, sample row q, from column ia
 * (np * samples <= 64), with the renderer's offsets; sample (pixel pp,
 * column sample p) is entry pp * samples + p. */
void phong__test_dbatch_row(const struct phong__ctx *x, uint32_t j, uint32_t q, uint32_t ia, uint32_t np,
                            int *hit, double (*rgb)[3]);

#endif
