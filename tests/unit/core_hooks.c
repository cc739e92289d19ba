/* core_hooks.c -- the test entry points of core/phong_test.h: the kernels'
 * static batch functions, reached by including the kernels' sources (h2o's
 * way), so that nothing of this is in the product.
 *
 * test_phong links this object in place of phong_float.o and phong_dbatch.o,
 * compiled with the same flags (mk/core.mk, CORE_KERNEL_CFLAGS): it renders
 * with the same code the product does. */
#include "core/phong_float.c"
#include "core/phong_dbatch.c"

#include "core/phong_test.h"

float phong__test_pow_float(float omx, double n)
{
    struct fbatch bb, *b = &bb;
    memset(b, 0, sizeof bb);
    b->OM[0] = omx > 1.0f ? 1.0f : omx;
    if (n >= 1 && n <= 1048576 && n == floor(n)) f_ipow(b, 1, (uint32_t)n);
    else f_rpow(b, 1, (float)n);
    return b->PW[0];
}

void phong__test_quant16(const double *v, uint32_t *q, int n)
{
    int32_t t[DBATCH];
    for (int m0 = 0; m0 < n; m0 += DBATCH) {
        int c = n - m0 < DBATCH ? n - m0 : DBATCH;
        d_quant16(v + m0, t, c);
        for (int m = 0; m < c; m++) q[m0 + m] = (uint32_t)t[m];
    }
}

void phong__test_dbatch_trace(const struct phong__ctx *x, const double *X, int n, double Y, int *hit,
                              double (*rgb)[3])
{
    struct dbatch b;
    if (n > DBATCH) n = DBATCH;
    memcpy(b.X, X, sizeof(double) * (size_t)n);
    d_trace(x, &b, n, Y, PHONG__CLAMPED);
    for (int m = 0; m < n; m++) {
        hit[m] = b.hit[m] != 0;
        for (int c = 0; c < 3; c++) rgb[m][c] = b.C[c][m];
    }
}

void phong__test_dbatch_row(const struct phong__ctx *x, uint32_t j, uint32_t q, uint32_t ia, uint32_t np,
                            int *hit, double (*rgb)[3])
{
    uint32_t k = x->s->image.samples;
    double sxp[16];
    for (uint32_t p = 0; p < k; p++) sxp[p] = (p + 0.5) / k;
    struct dbatch b;
    d_offsets(&b, np, k, ia, sxp, (double)x->s->image.width, x->sx);
    phong__test_dbatch_trace(x, b.X, (int)(np * k), phong__Y(x, j, q), hit, rgb);
}
