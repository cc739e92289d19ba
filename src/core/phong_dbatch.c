/* phong_dbatch.c -- the DOUBLE image path's batched kernel.
 *
 * The same arithmetic as the scalar DOUBLE path (phong__trace_double and
 * shade_light in phong_shade.c), operation for operation and in the same order, on
 * structure-of-arrays batches of up to DBATCH samples of one row: one
 * branch-free loop for the ray/sphere geometry, then a few branch-free loops
 * per light (the branches on a light's type and flags are loop-invariant and
 * unswitched). Every scalar branch becomes a select on the same predicate, so
 * each lane computes the bits the scalar code computes: the batch is a
 * re-scheduling of the same IEEE operations (-std=c11 contracts no fma, no
 * flag here reassociates), not a second approximation, and an image is bit
 * for bit the scalar path's (tested on random scenes). Hence also regions
 * stitch and threads agree exactly, wherever a batch starts.
 *
 * The scalar code's rare branches are kept by lane, not by scene:
 * - a square outside (1e-290, 1e290) (normalize_fast's and len_fast's
 *   scaled fallback: a ray through the exact centre, a light at the hit
 *   point, absurd scales) marks the sample "redo", and the scalar
 *   phong__trace_double recomputes that one sample;
 * - s^n: n = 0 and n = 1 as pow_from_1m; an integer n <= 65536 by binary
 *   powering in the batch (a lane whose partial power falls below 1e-290
 *   takes pow_from_1m's exp/log1p form, per lane); any other n by libm's
 *   exp(n log1p(-(1 - s))), per active lane (the scalar code's own calls),
 *   skipped where n (1 - s) > 800 proves the result 0 (d_pow_exp).
 * So the kernel needs no conditioning gate for accuracy; phong__dbatch_ok
 * only keeps out scenes where it could not help (more lights than the
 * precomputed table, scales where most lanes would be redone).
 *
 * Output: phong__finish_pixel's pixel values, by the same expressions, then
 * the codes of the same functions: 8 bit by phong__encode8 (the threshold
 * tables), 16-bit linear in the batch with phong_quantize's own arithmetic
 * (p = v * 65535, floor, half up) and, where the fraction is exactly one
 * half -- the only case where phong_quantize's fma error term decides --
 * phong_quantize itself (tested against it on random values and ties).
 * 16-bit sRGB pixels (a pow per channel) go through phong__finish_pixel.
 *
 * The loops are compiled for AVX-512, AVX2 and baseline x86-64
 * (target_clones; the same IEEE operations, so the same bits, on each).
 * Unlike the float path's, these loops are bound by the divider and the
 * square root (the scalar code's own divisions and roots, which must stay),
 * so the widest vectors (AVX-512's eight lanes) pay where the CPU has them.
 */
#include "phong.h"
#include "core/phong_kernels.h"

#include <float.h>
#include <math.h>
#include <string.h>

#define DBATCH 64 /* samples per batch: ~20 KB of stack (L1-resident passes) */
_Static_assert(DBATCH % 8 == 0, "d_pow works on groups of eight lanes");

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define PHONG__DCLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define PHONG__DCLONES
#endif

struct dbatch {
    double X[DBATCH]; /* the screen offset, phong__X's bits */
    double Dx[DBATCH], Dy[DBATCH], Dz[DBATCH];
    double Px[DBATCH], Py[DBATCH], Pz[DBATCH];
    double Nx[DBATCH], Ny[DBATCH], Nz[DBATCH];
    double Vx[DBATCH], Vy[DBATCH], Vz[DBATCH];
    double hit[DBATCH];  /* 1: the ray hits (scalar trace_double returns 1) */
    double redo[DBATCH]; /* 1: the scalar code takes a rare branch here: trace it */
    double A[9][DBATCH]; /* acc[term][channel] of phong__shade_all, term * 3 + channel */
    /* one light's per-sample values between the passes */
    double Lx[DBATCH], Ly[DBATCH], Lz[DBATCH], DEN[DBATCH], ACT[DBATCH];
    double OM[DBATCH], SPOT[DBATCH], G[DBATCH], PW[DBATCH];
    long long T0[DBATCH]; /* scratch of d_pow: the lanes that take its exp/log1p form */
    double C[3][DBATCH]; /* the clamped colour, 0 where the sample misses */
};

/* ---- geometry: phong__trace_double up to the shading ---- */

static inline __attribute__((always_inline)) void
d_geometry_body(const struct phong__ctx *x, struct dbatch *b, int M, double Y, const int persp,
                const int localv, const int ocut)
{
    const double r = x->r, irp = 1 / x->r, irn = -1 / x->r;
    const double wx = x->w[0], wy = x->w[1], wz = x->w[2];
    const double ux = x->u[0], uy = x->u[1], uz = x->u[2];
    const double vx = x->v[0], vy = x->v[1], vz = x->v[2];
    const double gl = x->glen;
    for (int m = 0; m < M; m++) {
        double X = b->X[m];
        double Dx, Dy, Dz, fx, fy, fz, tau0, ir, redo = 0;
        if (persp) {
            double dx = wx + X * ux + Y * vx;
            double dy = wy + X * uy + Y * vy;
            double dz = wz + X * uz + Y * vz;
            double dl = sqrt(dx * dx + dy * dy + dz * dz);
            Dx = dx / dl;
            Dy = dy / dl;
            Dz = dz / dl;
            fx = x->LAp[0] + gl * (X * ux + Y * vx);
            fy = x->LAp[1] + gl * (X * uy + Y * vy);
            fz = x->LAp[2] + gl * (X * uz + Y * vz);
            tau0 = gl * dl;
            ir = x->eye_inside ? irn : irp;
        } else {
            Dx = wx;
            Dy = wy;
            Dz = wz;
            double lx = X * ux + Y * vx, ly = X * uy + Y * vy, lz = X * uz + Y * vz;
            fx = x->LAp[0] + lx;
            fy = x->LAp[1] + ly;
            fz = x->LAp[2] + lz;
            tau0 = gl;
            ir = irp;
            if (ocut) {
                /* inside = len_fast(o) < r, o the ray's origin */
                double ox = x->Ep[0] + lx, oy = x->Ep[1] + ly, oz = x->Ep[2] + lz;
                double o2 = ox * ox + oy * oy + oz * oz;
                redo = o2 > 1e-290 && o2 < 1e290 ? 0.0 : 1.0;
                ir = sqrt(o2) < r ? irn : irp;
            }
        }
        double bb = fx * Dx + fy * Dy + fz * Dz;
        double px = fx - bb * Dx, py = fy - bb * Dy, pz = fz - bb * Dz;
        double p2 = px * px + py * py + pz * pz;
        redo = p2 > 1e-290 && p2 < 1e290 ? redo : 1.0; /* len_fast(p)'s scaled branch */
        double pl = sqrt(p2);
        double sq = sqrt((r - pl) * (r + pl)); /* NaN where pl > r: a miss */
        double tn = tau0 - bb - sq, tf = tau0 - bb + sq;
        int h = (!(pl > r)) & ((tn > 0) | (tf > 0));
        double ss = (tn > 0 ? -1.0 : 1.0) * sq; /* the near root, else the far one */
        double Px = px + ss * Dx, Py = py + ss * Dy, Pz = pz + ss * Dz;
        b->Dx[m] = Dx;
        b->Dy[m] = Dy;
        b->Dz[m] = Dz;
        b->Px[m] = Px;
        b->Py[m] = Py;
        b->Pz[m] = Pz;
        b->Nx[m] = Px * ir;
        b->Ny[m] = Py * ir;
        b->Nz[m] = Pz * ir;
        b->Vx[m] = localv ? -Dx : x->Vinf[0];
        b->Vy[m] = localv ? -Dy : x->Vinf[1];
        b->Vz[m] = localv ? -Dz : x->Vinf[2];
        b->hit[m] = h ? 1.0 : 0.0;
        b->redo[m] = redo;
        /* the accumulators start at zero here, in the same pass (not nine
         * memset calls per batch) */
        for (int t = 0; t < 9; t++) b->A[t][m] = 0;
    }
}

PHONG__DCLONES
static void d_geometry(const struct phong__ctx *x, struct dbatch *b, int M, double Y)
{
    if (x->persp && x->localv) d_geometry_body(x, b, M, Y, 1, 1, 0);
    else if (x->persp) d_geometry_body(x, b, M, Y, 1, 0, 0);
    else if (x->ortho_cut) d_geometry_body(x, b, M, Y, 0, 0, 1);
    else d_geometry_body(x, b, M, Y, 0, 0, 0);
}

/* ---- s^n: pow_from_1m by lane ---- */

/* pow_from_1m's exp/log1p form for omx in (0, 1), and 0 without the calls
 * where that form is 0 anyway: log1p(-omx) <= -omx (1 - 2^-51) (its error
 * is below an ulp, and log1p(-t) < -t), so n omx > 800 makes the argument
 * below -799, and exp of anything below -745.2 (under half the least
 * subnormal) is 0. Most of a high-shininess sphere is there. */
static inline __attribute__((always_inline)) double d_pow_exp(double omx, double n)
{
    return n * omx > 800 ? 0.0 : exp(n * log1p(-omx));
}

/* Four doubles; a 32-byte vector may not cross a function boundary in the
 * default, non-AVX ABI, so the select is a macro: where the lane mask c is
 * set x, else y (bit masks, no arithmetic). */
typedef double d_v4d __attribute__((vector_size(32)));
typedef long long d_v4l __attribute__((vector_size(32)));
#define D_SEL(c, x, y) ((d_v4d)(((d_v4l)(c) & (d_v4l)(x)) | (~(d_v4l)(c) & (d_v4l)(y))))

/* PW[m] = pow_from_1m(OM[m], n) wherever ACT[m] (other lanes: any value;
 * om[M] up to the next multiple of 8 is overwritten, a padding). */
PHONG__DCLONES
static void d_pow(struct dbatch *b, double *om, double *pw, const double *act, int M, double n)
{
    if (n == 0) {
        for (int m = 0; m < M; m++) pw[m] = 1;
        return;
    }
    if (n == 1) {
        for (int m = 0; m < M; m++) pw[m] = om[m] >= 1 ? 0.0 : om[m] <= 0 ? 1.0 : 1 - om[m];
        return;
    }
    if (n <= 65536 && n == floor(n)) {
        /* binary powering as pow_from_1m; u marks a lane whose partial power
         * fell below 1e-290 (there pow_from_1m returns the exp/log1p form);
         * its power is reset to 1 so that no later product is subnormal.
         * Eight lanes at a time through all the bits, so that a, u and s
         * stay in registers (each lane's operations are the same whatever
         * the grouping; the selects are bit masks); the last group's lanes
         * past M compute on a padding of om. */
        long long *flag = b->T0;
        uint32_t k = (uint32_t)n;
        int top = 31;
        while (!(k >> top & 1u)) top--;
        for (int m = M; m < DBATCH && (m & 7); m++) om[m] = 0.5;
        const d_v4d one = {1, 1, 1, 1}, tiny = {1e-290, 1e-290, 1e-290, 1e-290}, zero = {0, 0, 0, 0};
        d_v4l any = {0, 0, 0, 0};
        for (int m0 = 0; m0 < M; m0 += 8) {
            d_v4d s0, s1;
            memcpy(&s0, om + m0, sizeof s0);
            memcpy(&s1, om + m0 + 4, sizeof s1);
            s0 = one - s0;
            s1 = one - s1;
            d_v4d a0 = s0, a1 = s1, u0 = zero, u1 = zero;
            for (int bit = top - 1; bit >= 0; bit--) {
                d_v4d t0 = a0 * a0, t1 = a1 * a1;
                if (k >> bit & 1u) {
                    t0 = t0 * s0;
                    t1 = t1 * s1;
                }
                u0 = D_SEL(t0 < tiny, one, u0);
                u1 = D_SEL(t1 < tiny, one, u1);
                a0 = D_SEL(u0 != zero, one, t0);
                a1 = D_SEL(u1 != zero, one, t1);
            }
            /* pw as pow_from_1m's first tests; all eight lanes are stored
             * (pw and flag have room up to DBATCH, the lanes past M are
             * never read) */
            d_v4d o0, o1, c0, c1;
            memcpy(&o0, om + m0, sizeof o0);
            memcpy(&o1, om + m0 + 4, sizeof o1);
            memcpy(&c0, act + m0, sizeof c0);
            memcpy(&c1, act + m0 + 4, sizeof c1);
            a0 = D_SEL(o0 >= one, zero, D_SEL(o0 <= zero, one, a0));
            a1 = D_SEL(o1 >= one, zero, D_SEL(o1 <= zero, one, a1));
            memcpy(pw + m0, &a0, sizeof a0);
            memcpy(pw + m0 + 4, &a1, sizeof a1);
            /* the lanes that take the exp/log1p form: left the powering,
             * active, and omx in (0, 1) */
            d_v4l f0 = (u0 != zero) & (c0 != zero) & (o0 < one) & (o0 > zero);
            d_v4l f1 = (u1 != zero) & (c1 != zero) & (o1 < one) & (o1 > zero);
            memcpy(flag + m0, &f0, sizeof f0);
            memcpy(flag + m0 + 4, &f1, sizeof f1);
            any = any | f0 | f1;
        }
        if (!(any[0] | any[1] | any[2] | any[3])) return;
        for (int m = 0; m < M; m++)
            if (flag[m] != 0) pw[m] = d_pow_exp(om[m], n);
        return;
    }
    for (int m = 0; m < M; m++) {
        double o = om[m];
        pw[m] = o >= 1 ? 0.0 : o <= 0 ? 1.0 : act[m] != 0 ? d_pow_exp(o, n) : 0.0;
    }
}

/* ---- one light: shade_light by lane ---- */

/* The direction to the light, the attenuation's denominator, the cone test
 * and 1 - c for the spot power; ACT = the light reaches the lane. */
static inline __attribute__((always_inline)) void
d_light_geom_body(const struct phong__light *l, struct dbatch *b, int M, const enum phong_light_type type,
                  const int cone, const int sexp)
{
    for (int m = 0; m < M; m++) {
        double Lx = l->L[0], Ly = l->L[1], Lz = l->L[2], den = 1, act = b->hit[m];
        if (type != PHONG_LIGHT_DIRECTIONAL) {
            double lx = l->pos[0] - b->Px[m], ly = l->pos[1] - b->Py[m], lz = l->pos[2] - b->Pz[m];
            double d2 = lx * lx + ly * ly + lz * lz;
            int fast = d2 > 1e-290 && d2 < 1e290; /* else normalize_fast's scaled branch */
            b->redo[m] = fast ? b->redo[m] : b->redo[m] + act;
            act = fast ? act : 0.0;
            double d = sqrt(d2);
            Lx = lx / d;
            Ly = ly / d;
            Lz = lz / d;
            den = l->kc + l->kl * d + l->kq * d * d;
            if (type == PHONG_LIGHT_SPOT && cone) {
                double c = -(Lx * l->S[0] + Ly * l->S[1] + Lz * l->S[2]);
                act = c < l->cosc ? 0.0 : act;
                if (sexp) {
                    double sx = Lx + l->S[0], sy = Ly + l->S[1], sz = Lz + l->S[2];
                    b->OM[m] = (sx * sx + sy * sy + sz * sz) / 2; /* 1 - c = |L + S|^2 / 2 */
                }
            }
        }
        b->Lx[m] = Lx;
        b->Ly[m] = Ly;
        b->Lz[m] = Lz;
        b->DEN[m] = den;
        b->ACT[m] = act;
    }
}

PHONG__DCLONES
static void d_light_geom(const struct phong__light *l, struct dbatch *b, int M)
{
    /* a spot light without a cone (cutoff 180) is lit as a point light */
    if (l->type == PHONG_LIGHT_DIRECTIONAL) d_light_geom_body(l, b, M, PHONG_LIGHT_DIRECTIONAL, 0, 0);
    else if (l->type == PHONG_LIGHT_POINT || !l->cone) d_light_geom_body(l, b, M, PHONG_LIGHT_POINT, 0, 0);
    else if (l->expo == 0) d_light_geom_body(l, b, M, PHONG_LIGHT_SPOT, 1, 0);
    else d_light_geom_body(l, b, M, PHONG_LIGHT_SPOT, 1, 1);
}

/* wmul of phong_shade.c: w * g, and 0 for a zero weight (inf never meets 0) */
static inline __attribute__((always_inline)) double d_wmul(double w, double g)
{
    return w == 0 ? 0.0 : w * g;
}

/* g = att * spot, the ambient and diffuse terms, and for the specular the
 * factor's inputs: G = g, OM = 1 - s, ACT = diffuse side (and spot != 0).
 * spec: 0 none, 2 Phong, 3 Blinn-Phong. */
static inline __attribute__((always_inline)) void
d_light_add_body(const struct phong__light *l, struct dbatch *b, int M, const int sexp, const int has_a,
                 const int has_d, const int spec)
{
    const double wa0 = l->wa[0], wa1 = l->wa[1], wa2 = l->wa[2];
    const double wd0 = l->wd[0], wd1 = l->wd[1], wd2 = l->wd[2];
    for (int m = 0; m < M; m++) {
        double spot = sexp ? b->SPOT[m] : 1.0;
        int act = b->ACT[m] != 0 && (!sexp || spot != 0);
        double g = spot / b->DEN[m];
        g = g <= DBL_MAX ? g : DBL_MAX;
        if (has_a) {
            b->A[0][m] = act ? b->A[0][m] + d_wmul(wa0, g) : b->A[0][m];
            b->A[1][m] = act ? b->A[1][m] + d_wmul(wa1, g) : b->A[1][m];
            b->A[2][m] = act ? b->A[2][m] + d_wmul(wa2, g) : b->A[2][m];
        }
        double Lx = b->Lx[m], Ly = b->Ly[m], Lz = b->Lz[m];
        double Nx = b->Nx[m], Ny = b->Ny[m], Nz = b->Nz[m];
        double ndl = Nx * Lx + Ny * Ly + Nz * Lz;
        int act2 = act & (ndl > 0); /* no diffuse, and no specular leak behind the surface */
        ndl = ndl > 1 ? 1.0 : ndl;
        if (has_d) {
            double fd = ndl * g;
            b->A[3][m] = act2 ? b->A[3][m] + d_wmul(wd0, fd) : b->A[3][m];
            b->A[4][m] = act2 ? b->A[4][m] + d_wmul(wd1, fd) : b->A[4][m];
            b->A[5][m] = act2 ? b->A[5][m] + d_wmul(wd2, fd) : b->A[5][m];
        }
        if (spec) {
            double omx;
            double Vx = b->Vx[m], Vy = b->Vy[m], Vz = b->Vz[m];
            if (spec == 2) {
                /* 1 - R.V = |R - V|^2 / 2 with R = 2 ndl N - L */
                double dx = 2 * ndl * Nx - Lx - Vx, dy = 2 * ndl * Ny - Ly - Vy, dz = 2 * ndl * Nz - Lz - Vz;
                omx = (dx * dx + dy * dy + dz * dz) / 2;
            } else {
                /* normalize3(L + V): scaled by the largest component */
                double hx = Lx + Vx, hy = Ly + Vy, hz = Lz + Vz;
                double ax = fabs(hx), ay = fabs(hy), az = fabs(hz);
                double myz = ay > az ? ay : az;
                double mx = ax > myz ? ax : myz;
                double md = mx == 0 ? 1.0 : mx;
                double yx = hx / md, yy = hy / md, yz = hz / md;
                double yl = sqrt(yx * yx + yy * yy + yz * yz);
                double ex = Nx - yx / yl, ey = Ny - yy / yl, ez = Nz - yz / yl;
                double o = (ex * ex + ey * ey + ez * ez) / 2; /* 1 - N.H = |N - H|^2 / 2 */
                omx = mx == 0 ? 1.0 : o;                      /* s = 0 where L + V = 0 */
            }
            b->OM[m] = omx;
            b->G[m] = g;
            b->ACT[m] = act2 ? 1.0 : 0.0;
        }
    }
}

#define D_ADD(S, A, D)                                                                             \
    do {                                                                                           \
        if (spec == 0) d_light_add_body(l, b, M, S, A, D, 0);                                      \
        else if (spec == 2) d_light_add_body(l, b, M, S, A, D, 2);                                 \
        else d_light_add_body(l, b, M, S, A, D, 3);                                                \
    } while (0)

PHONG__DCLONES
static void d_light_add(const struct phong__light *l, struct dbatch *b, int M, int sexp, int spec)
{
    if (sexp) {
        if (l->has_a && l->has_d) D_ADD(1, 1, 1);
        else if (l->has_a) D_ADD(1, 1, 0);
        else if (l->has_d) D_ADD(1, 0, 1);
        else D_ADD(1, 0, 0);
    } else {
        if (l->has_a && l->has_d) D_ADD(0, 1, 1);
        else if (l->has_a) D_ADD(0, 1, 0);
        else if (l->has_d) D_ADD(0, 0, 1);
        else D_ADD(0, 0, 0);
    }
}

PHONG__DCLONES
static void d_spec_add(const struct phong__light *l, struct dbatch *b, int M)
{
    const double ws0 = l->ws[0], ws1 = l->ws[1], ws2 = l->ws[2];
    for (int m = 0; m < M; m++) {
        double f = b->PW[m];
        int act = b->ACT[m] != 0 && f != 0;
        double fg = f * b->G[m];
        b->A[6][m] = act ? b->A[6][m] + d_wmul(ws0, fg) : b->A[6][m];
        b->A[7][m] = act ? b->A[7][m] + d_wmul(ws1, fg) : b->A[7][m];
        b->A[8][m] = act ? b->A[8][m] + d_wmul(ws2, fg) : b->A[8][m];
    }
}

static void d_light(const struct phong__ctx *x, const struct phong__light *l, struct dbatch *b, int M)
{
    int sexp = l->type == PHONG_LIGHT_SPOT && l->cone && l->expo != 0;
    int spec = !l->has_s ? 0 : x->blinn ? 3 : 2;
    d_light_geom(l, b, M);
    if (sexp) d_pow(b, b->OM, b->SPOT, b->ACT, M, l->expo);
    d_light_add(l, b, M, sexp, spec);
    if (!spec) return;
    d_pow(b, b->OM, b->PW, b->ACT, M, x->shin);
    d_spec_add(l, b, M);
}

/* I = base + ambient + diffuse + specular, clamped to [0, 1] (or not:
 * phong__trace_double's clamp choice); 0 for a miss */
PHONG__DCLONES
static void d_clamp(const struct phong__ctx *x, struct dbatch *b, int M, enum phong__clamp clamp)
{
    for (int c = 0; c < 3; c++) {
        const double base = x->base[c];
        if (clamp == PHONG__UNCLAMPED) {
            for (int m = 0; m < M; m++) {
                double I = base + b->A[c][m] + b->A[3 + c][m] + b->A[6 + c][m];
                b->C[c][m] = b->hit[m] != 0 ? I : 0.0;
            }
            continue;
        }
        for (int m = 0; m < M; m++) {
            double I = base + b->A[c][m] + b->A[3 + c][m] + b->A[6 + c][m];
            double v = I > 0 ? I : 0.0;
            v = v > 1 ? 1.0 : v;
            b->C[c][m] = b->hit[m] != 0 ? v : 0.0;
        }
    }
}

/* The whole batch: geometry, lights, clamp, and the scalar trace where a
 * lane takes one of the scalar code's rare branches. */
static void d_trace(const struct phong__ctx *x, struct dbatch *b, int M, double Y,
                    enum phong__clamp clamp)
{
    d_geometry(x, b, M, Y);
    for (int i = 0; i < x->nfast; i++) d_light(x, &x->lc[i], b, M);
    d_clamp(x, b, M, clamp);
    for (int m = 0; m < M; m++) {
        if (b->redo[m] == 0) continue;
        double c[3];
        int h = phong__trace_double(x, b->X[m], Y, c, clamp);
        b->hit[m] = h ? 1.0 : 0.0;
        for (int k = 0; k < 3; k++) b->C[k][m] = h ? c[k] : 0.0;
    }
}

/* ---- output ---- */

/* phong_quantize(v, 16) for v already in the batch: the same p = v * 65535,
 * floor and half-up comparison; at an exact tie (the only case where
 * phong_quantize's fma error term decides) phong_quantize itself. */
PHONG__DCLONES
static void d_quant16(const double *v, int32_t *q, int n)
{
    int ties = 0;
    for (int m = 0; m < n; m++) {
        double a = v[m];
        double p = a * 65535.0;
        double fl = floor(p);
        double fr = p - fl;
        int in = (a > 0) & (a < 1);
        ties |= in & (fr == 0.5);
        int32_t k = (int32_t)(in ? fl : 0.0) + (fr > 0.5);
        k = in ? k : 0;
        q[m] = a >= 1 ? 65535 : k;
    }
    if (!ties) return;
    for (int m = 0; m < n; m++) {
        double p = v[m] * 65535.0;
        if (v[m] > 0 && v[m] < 1 && p - floor(p) == 0.5) q[m] = (int32_t)phong_quantize(v[m], 16);
    }
}

/* phong__finish_pixel for np pixels whose hit samples sum to S[c][p], NH[p]
 * of them hitting, written to the row from column col0 (or, with cols, at
 * the row columns cols[p]): the same values
 * (the same expressions), and the codes of the same functions -- 8 bit:
 * phong__encode8 with the image's table (alpha: the linear one); 16-bit
 * linear: d_quant16. Not for 16-bit sRGB. */
PHONG__DCLONES
static void d_finish(const struct phong__out *o, void *row, uint32_t col0, const uint32_t *cols,
                     const double (*S)[DBATCH], const double *NH, uint32_t np)
{
    double v[4 * DBATCH];
    int32_t q[4 * DBATCH];
    const double kk = o->kk;
    const int alpha = o->alpha;
    for (int c = 0; c < 3; c++) {
        const double bg = o->bgc[c];
        const double *Sc = S[c];
        double *vc = v + (size_t)c * np;
        if (kk == 1) {
            /* one sample: the expressions below with nhit = kk = 1 are
             * (S + 0 bg) / 1 and S / 1, S itself (S is a clamped colour, +0
             * or more, and bg is finite): the same bits without the division */
            for (uint32_t p = 0; p < np; p++) vc[p] = NH[p] == 0 ? 0.0 : Sc[p];
        } else if (alpha) {
            for (uint32_t p = 0; p < np; p++) /* straight colour: the hitting samples' mean */
                vc[p] = NH[p] == 0 ? 0.0 : Sc[p] / NH[p];
        } else {
            for (uint32_t p = 0; p < np; p++) /* (kk - nhit) is exact in double */
                vc[p] = NH[p] == 0 ? 0.0 : (Sc[p] + (kk - NH[p]) * bg) / kk;
        }
    }
    if (alpha)
        for (uint32_t p = 0; p < np; p++) v[3 * np + p] = NH[p] / kk;
    int nv = (int)(np * (alpha ? 4 : 3));
    if (o->bits == 16) {
        d_quant16(v, q, nv);
    } else {
        for (int m = 0; m < 3 * (int)np; m++) q[m] = (int32_t)phong__encode8(o->t8, v[m]);
        for (int m = 3 * (int)np; m < nv; m++) q[m] = (int32_t)phong__encode8(o->lin8, v[m]);
    }
    const int32_t *q0 = q, *q1 = q + np, *q2 = q + 2 * np, *q3 = q + 3 * np;
    const unsigned ch = o->ch;
    const int32_t bg0 = (int32_t)o->bgq[0], bg1 = (int32_t)o->bgq[1], bg2 = (int32_t)o->bgq[2];
#define D_STORE(T, COL)                                                                            \
    do {                                                                                           \
        for (uint32_t p = 0; p < np; p++) {                                                        \
            T *out = (T *)row + (size_t)(COL) * ch;                                                \
            int hit = NH[p] != 0;                                                                  \
            out[0] = (T)(hit ? q0[p] : bg0);                                                       \
            out[1] = (T)(hit ? q1[p] : bg1);                                                       \
            out[2] = (T)(hit ? q2[p] : bg2);                                                       \
            if (ch == 4) out[3] = (T)(hit ? q3[p] : 0);                                            \
        }                                                                                          \
    } while (0)
    if (cols && o->bits == 16) D_STORE(uint16_t, cols[p]);
    else if (cols) D_STORE(uint8_t, cols[p]);
    else if (o->bits == 16) D_STORE(uint16_t, col0 + p);
    else D_STORE(uint8_t, col0 + p);
#undef D_STORE
}

/* phong__finish_pixel for linear output (finish_linear, and
 * phong__put_background for a pixel no sample hit), np pixels at a time,
 * written from column col0 (or at cols[p]): the same expressions, so the
 * same doubles, without a call per pixel. */
static inline __attribute__((always_inline)) void
d_finish_linear_body(const struct phong__out *o, double *row, uint32_t col0, const uint32_t *cols,
                     const double (*S)[DBATCH], const double *NH, uint32_t np, const unsigned ch,
                     const int alpha)
{
    const double kk = (double)o->kk;
    double bg[3];
    for (int c = 0; c < 3; c++) bg[c] = alpha ? 0 : o->bgl[c]; /* a miss as given; alpha: nothing */
    for (uint32_t p = 0; p < np; p++) {
        double *out = row + (size_t)(cols ? cols[p] : col0 + p) * ch;
        const double nh = NH[p];
        const int hit = nh != 0;
        for (int c = 0; c < 3; c++) {
            /* what the missing samples add: (kk - nhit) times the background */
            double miss = alpha ? 0 : (kk - nh) * bg[c];
            out[c] = hit ? (S[c][p] + miss) / kk : bg[c];
        }
        if (ch == 4) out[3] = hit ? nh / kk : 0;
    }
}

PHONG__DCLONES
static void d_finish_linear(const struct phong__out *o, void *row, uint32_t col0, const uint32_t *cols,
                            const double (*S)[DBATCH], const double *NH, uint32_t np)
{
    /* the channel count and alpha as constants, so that the stores of the
     * common case (RGB, consecutive columns) are plain */
    if (o->ch == 3 && !o->alpha && !cols) d_finish_linear_body(o, row, col0, NULL, S, NH, np, 3, 0);
    else if (o->ch == 3) d_finish_linear_body(o, row, col0, cols, S, NH, np, 3, o->alpha);
    else d_finish_linear_body(o, row, col0, cols, S, NH, np, 4, o->alpha);
}

/* The screen offsets of the batch: phong__X's operations (2 (i + sx) / W -
 * 1, times sx) with sx = (p + 0.5) / k hoisted; i + sx is formed from the
 * exact double of the column, as phong__X's conversion gives it. */
PHONG__DCLONES
static void d_offsets(struct dbatch *b, uint32_t np, uint32_t k, uint32_t ia, const double *sxp, double W,
                      double sxs)
{
    const double i0 = (double)ia;
    if (k == 1) {
        const double s0 = sxp[0];
        for (int m = 0; m < (int)np; m++) b->X[m] = (2 * ((i0 + m) + s0) / W - 1) * sxs;
        return;
    }
    for (uint32_t p = 0; p < k; p++) {
        const double sp = sxp[p];
        for (int pp = 0; pp < (int)np; pp++) b->X[(uint32_t)pp * k + p] = (2 * ((i0 + pp) + sp) / W - 1) * sxs;
    }
}

/* S[c][pp] += the colours of pixel pp's k samples, in the scalar order (p
 * ascending; a miss adds +0 to a sum >= +0, which changes no bit) */
PHONG__DCLONES
static void d_accumulate(const struct dbatch *b, double (*S)[DBATCH], double *NH, uint32_t np, uint32_t k)
{
    for (uint32_t p = 0; p < k; p++)
        for (int pp = 0; pp < (int)np; pp++) {
            uint32_t m = (uint32_t)pp * k + p;
            NH[pp] += b->hit[m];
            S[0][pp] += b->C[0][m];
            S[1][pp] += b->C[1][m];
            S[2][pp] += b->C[2][m];
        }
}

bool phong__dbatch_ok(const struct phong__ctx *x)
{
    /* Accuracy needs no gate (the kernel is the scalar arithmetic); these
     * only keep out what the batch cannot speed up: lights beyond the
     * precomputed table, and radii whose squares (the ray's closest
     * approach, distances to lights) would mostly leave (1e-290, 1e290)
     * and be redone by the scalar code anyway. */
    return !x->overflow && x->r >= 1e-100 && x->r <= 1e100 && x->s->image.samples <= 16;
}

/* n pixels of row j in batches: the columns c0 .. c0 + n - 1 (cols NULL), or
 * cols[0..n) (any order, each at most once: the float path's scattered
 * fallbacks, a batch lane each instead of a scalar trace). A gathered
 * column's offsets are d_offsets' expression for that column (the column's
 * exact double plus the sample's fraction), so either way a pixel gets the
 * bytes of the scalar loop. */
static void render_batches(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                           uint32_t c0, const uint32_t *cols, uint32_t n, void *row)
{
    const struct phong_image *im = &x->s->image;
    uint32_t k = im->samples, rx = im->region[0];
    uint32_t chp = DBATCH / k; /* pixels per batch */
    struct dbatch b;
    double S[3][DBATCH], NH[DBATCH];
    uint32_t rc[DBATCH]; /* the row-relative columns of a gathered batch */
    double sxp[16], W = (double)im->width, sxs = x->sx;
    for (uint32_t p = 0; p < k; p++) sxp[p] = (p + 0.5) / k; /* phong__X's sx */
    /* 16-bit sRGB (a pow per channel): phong__finish_pixel; linear doubles: d_finish_linear */
    const bool batch_out = !o->linear && (o->bits == 8 || !o->srgb);
    const enum phong__clamp clamp = o->linear ? PHONG__UNCLAMPED : PHONG__CLAMPED;
    for (uint32_t ia = 0; ia < n; ia += chp) {
        uint32_t np = n - ia < chp ? n - ia : chp;
        int M = (int)(np * k);
        /* the offsets do not depend on the sample row q: once per batch */
        if (!cols) {
            d_offsets(&b, np, k, c0 + ia, sxp, W, sxs);
            for (uint32_t pp = 0; pp < np; pp++) rc[pp] = c0 + ia + pp - rx;
        } else {
            for (uint32_t pp = 0; pp < np; pp++) {
                rc[pp] = cols[ia + pp] - rx;
                for (uint32_t p = 0; p < k; p++)
                    b.X[pp * k + p] = (2 * ((double)cols[ia + pp] + sxp[p]) / W - 1) * sxs;
            }
        }
        const double(*sums)[DBATCH] = (const double(*)[DBATCH])S;
        const double *nhit = NH;
        if (k == 1) {
            /* the pixel is its sample: the scalar sum +0 + c is c (c >= +0) */
            d_trace(x, &b, M, phong__Y(x, j, 0), clamp);
            sums = (const double(*)[DBATCH])b.C;
            nhit = b.hit;
        } else {
            for (int c = 0; c < 3; c++) memset(S[c], 0, sizeof(double) * np);
            memset(NH, 0, sizeof(double) * np);
            for (uint32_t q = 0; q < k; q++) {
                d_trace(x, &b, M, phong__Y(x, j, q), clamp);
                d_accumulate(&b, S, NH, np, k);
            }
        }
        if (batch_out) {
            d_finish(o, row, cols ? 0 : c0 + ia - rx, cols ? rc : NULL, sums, nhit, np);
        } else if (o->linear) {
            d_finish_linear(o, row, cols ? 0 : c0 + ia - rx, cols ? rc : NULL, sums, nhit, np);
        } else {
            for (uint32_t pp = 0; pp < np; pp++) {
                double sum[3] = {sums[0][pp], sums[1][pp], sums[2][pp]};
                phong__finish_pixel(o, row, rc[pp], sum, (unsigned)nhit[pp]);
            }
        }
    }
}

uint64_t phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row)
{
    render_batches(x, o, j, c0, NULL, c1 - c0, row);
    return c1 - c0;
}

uint64_t phong__render_cols_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                   const uint32_t *cols, uint32_t n, void *row)
{
    render_batches(x, o, j, 0, cols, n, row);
    return n;
}
