/* phong_float.c -- the FLOAT image path and the choice between the paths.
 *
 * The float path works in units of the radius, relative to the centre, so
 * that radius 1e-30 and 1e30 scenes look alike to it, and on structure-of-
 * arrays batches of up to FBATCH samples of one row: one branch-free loop for
 * the ray/sphere geometry, then one branch-free loop per light (the branches
 * on a light's type and flags are loop-invariant and unswitched). s^n is
 * binary powering in double for an integer shininess (f_ipow), else small
 * log and exp polynomials (below), both vectorised; sqrt and division are
 * IEEE, so a lane and the scalar epilogue give the same bits and a pixel
 * never depends on where a batch starts (regions stitch exactly). With one
 * sample per pixel the 8-bit codes are formed straight from the batch
 * (f_codes: exact arithmetic for linear, the threshold table for sRGB).
 * The loops are compiled for AVX2 and for baseline x86-64 (target_clones;
 * the same IEEE operations, so the same bits, on either).
 *
 * When it is used (phong__fctx_init): only for 8-bit images, where float's
 * ~1e-7 relative error is ~3e-5 LSB, and only on well-conditioned scenes
 * (look_at within 4 r of C, the eye not within 1e-3 r of the surface,
 * shininess and spot exponents 0 or in [1, 1e5], spot cones of at least
 * ~2.6 degrees, lights within 1e6 r,
 * colours and attenuation in comfortable float ranges). Everything else is
 * rendered by the DOUBLE path.
 */
#include "phong.h"
#include "phong_impl.h"

#include <math.h>
#include <string.h>

#define FBATCH 128 /* samples per batch: ~14 KB of stack (L1-resident passes) */

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define PHONG__CLONES __attribute__((target_clones("avx2", "default")))
#else
#define PHONG__CLONES
#endif

static int in_range(double v, double lo, double hi)
{
    return v == 0 || (v >= lo && v <= hi);
}

bool phong__fctx_init(const struct phong__ctx *x, struct phong__fctx *f)
{
    const struct phong_scene *s = x->s;
    const struct phong_material *m = &s->material;
    double r = x->r;
    memset(f, 0, sizeof *f);
    if (s->image.bit_depth != 8 || x->overflow || s->image.samples > 16) return false;
    double la = sqrt(x->LAp[0] * x->LAp[0] + x->LAp[1] * x->LAp[1] + x->LAp[2] * x->LAp[2]);
    if (!(la <= 4 * r)) return false;
    if (x->persp) {
        if (!(x->glen / r <= 1e12)) return false;
        if (!(fabs(x->eye_dist / r - 1) >= 1e-3)) return false;
    } else {
        double pe = fabs(x->Ep[0] * x->w[0] + x->Ep[1] * x->w[1] + x->Ep[2] * x->w[2]);
        if (!(pe >= 1.001 * r) || !(x->sx / r <= 1e12) || !(x->glen / r <= 1e12)) return false;
    }
    bool spec = false;
    for (int i = 0; i < x->nfast; i++) spec = spec || x->lc[i].has_s;
    if (spec && !(m->shininess == 0 || (m->shininess >= 1 && m->shininess <= 1e5))) return false;
    for (int c = 0; c < 3; c++) {
        if (!(x->base[c] <= 1e20)) return false;
        f->base[c] = (float)x->base[c];
        f->w[c] = (float)x->w[c];
        f->u[c] = (float)x->u[c];
        f->v[c] = (float)x->v[c];
        f->LA[c] = (float)(x->LAp[c] / r);
        f->Vinf[c] = (float)x->Vinf[c];
    }
    f->gl = (float)(x->glen / r);
    f->shin = (float)m->shininess;
    /* integer shininess: binary powering in double (f_ipow) */
    f->ishin = m->shininess >= 1 && m->shininess <= 1048576 && m->shininess == floor(m->shininess)
                   ? (uint32_t)m->shininess
                   : 0;
    f->persp = x->persp;
    f->localv = x->localv;
    f->inside = x->eye_inside;
    f->blinn = x->blinn;
    f->nl = x->nfast;
    for (int i = 0; i < x->nfast; i++) {
        const struct phong__light *l = &x->lc[i];
        const struct phong_light *L = l->src;
        struct phong__flight *o = &f->l[i];
        o->type = l->type == PHONG_LIGHT_DIRECTIONAL ? 1 : l->type == PHONG_LIGHT_POINT ? 2 : 3;
        o->has_s = l->has_s;
        for (int c = 0; c < 3; c++) {
            double wa = m->ambient[c] * L->ambient[c];
            double wd = m->diffuse[c] * L->diffuse[c];
            double ws = m->specular[c] * L->specular[c];
            if (!in_range(wa, 1e-8, 1e20) || !in_range(wd, 1e-8, 1e20) || !in_range(ws, 1e-8, 1e20))
                return false;
            o->wa[c] = (float)wa;
            o->wd[c] = (float)wd;
            o->ws[c] = (float)ws;
            o->L[c] = (float)l->L[c];
            o->pos[c] = (float)(l->pos[c] / r);
            o->S[c] = (float)l->S[c];
        }
        if (o->type != 1) {
            double pl = sqrt(l->pos[0] * l->pos[0] + l->pos[1] * l->pos[1] + l->pos[2] * l->pos[2]);
            if (!(pl <= 1e6 * r)) return false;
            double kl = l->kl * r, kq = l->kq * r * r;
            if (!in_range(l->kc, 1e-12, 1e12) || !in_range(kl, 1e-12, 1e12) || !in_range(kq, 1e-12, 1e12))
                return false;
            o->kc = (float)l->kc;
            o->kl = (float)kl;
            o->kq = (float)kq;
        }
        if (o->type == 3) {
            o->cone = l->cone;
            /* the cone test compares 1 - c = |L + S|^2 / 2 (float, absolute
             * error ~1e-7 from the rounding of L) with 1 - cos(cutoff), formed
             * exactly as 2 sin^2(cutoff / 2): float cannot hold cos(cutoff) of
             * a narrow cone (cos(0.02 deg) = 1 - 6e-8 is half an ulp below 1).
             * Narrow cones, where that error is a visible part of the cone,
             * stay on the double path. */
            if (l->cone) {
                double hs = sin(L->cutoff * (M_PI / 360));
                double omc = L->cutoff == 90 ? 1 : 2 * hs * hs;
                if (!(omc >= 1e-3)) return false; /* cutoff >= ~2.6 degrees */
                o->cosc = (float)omc;
            }
            if (!(l->expo == 0 || (l->expo >= 1 && l->expo <= 1e5))) return false;
            o->expo = (float)l->expo;
        }
    }
    return true;
}

enum phong_path phong_choose_path(const struct phong_scene *s)
{
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    struct phong__fctx f;
    return phong__fctx_init(&x, &f) ? PHONG_PATH_FLOAT : PHONG_PATH_DOUBLE;
}

/* ---- branch-free float log and exp (vectorisable) ---- */

static inline float f_bits_to_float(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static inline uint32_t f_float_to_bits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

/* log(u) for u in [0, 1]; u = 0 gives about -88 (then exp gives ~0). */
static inline float f_log(float u)
{
    uint32_t bits = f_float_to_bits(u);
    int e = (int)(bits >> 23) - 127;
    float m = f_bits_to_float((bits & 0x7fffffu) | 0x3f800000u); /* [1, 2) */
    int big = m > 1.41421356f;
    m = big ? m * 0.5f : m;
    e = big ? e + 1 : e;
    float t = (m - 1.0f) / (m + 1.0f); /* m - 1 exact; |t| <= 0.172 */
    float t2 = t * t;
    float lm = 2.0f * t * (1.0f + t2 * (1.0f / 3 + t2 * (1.0f / 5 + t2 * (1.0f / 7 + t2 * (1.0f / 9)))));
    float ef = (float)e;
    return ef * 0.693145751953125f + (ef * 1.428606765330187e-06f + lm);
}

/* log1p(-omx) = log(1 - omx), accurate for small omx (Goldberg's trick:
 * log(u) * x / (u - 1) with u = 1 + x rounded, u - 1 exact). */
static inline float f_log1m(float omx)
{
    float xx = -omx;
    float u = 1.0f + xx;
    float um1 = u - 1.0f;
    float lu = f_log(u);
    return um1 == 0.0f ? xx : lu * (xx / um1);
}

/* exp(y) for y <= 0 (y below -87 gives ~1e-38). */
static inline float f_exp(float y)
{
    y = y < -87.0f ? -87.0f : y;
    float kf = (y * 1.44269504f + 12582912.0f) - 12582912.0f; /* round to nearest */
    float rr = (y - kf * 0.693145751953125f) - kf * 1.428606765330187e-06f;
    float p = 1.0f + rr * (1.0f + rr * (0.5f + rr * (1.0f / 6 + rr * (1.0f / 24 + rr * (1.0f / 120 + rr * (1.0f / 720 + rr * (1.0f / 5040)))))));
    int k = (int)kf;
    return p * f_bits_to_float((uint32_t)(k + 127) << 23);
}

/* x^n from omx = 1 - x, n = 0 or n >= 1 (the float path's range). */
static inline float f_pow1m(float omx, float n)
{
    omx = omx > 1.0f ? 1.0f : omx;
    return f_exp(n * f_log1m(omx));
}

struct fbatch {
    float dX[FBATCH], fX[FBATCH];
    float Px[FBATCH], Py[FBATCH], Pz[FBATCH];
    float Nx[FBATCH], Ny[FBATCH], Nz[FBATCH];
    float Vx[FBATCH], Vy[FBATCH], Vz[FBATCH];
    float I0[FBATCH], I1[FBATCH], I2[FBATCH];
    float hit[FBATCH];
    /* one light's per-sample factors between the passes of f_light */
    float G[FBATCH], FD[FBATCH], FS[FBATCH], OM[FBATCH], PW[FBATCH];
    uint8_t Q[3][FBATCH]; /* 8-bit codes, background included */
};

static inline __attribute__((always_inline)) void
f_geometry_body(const struct phong__fctx *F, struct fbatch *b, int M, float dY, float fY,
                const int persp, const int localv)
{
    const float wx = F->w[0], wy = F->w[1], wz = F->w[2];
    const float ux = F->u[0], uy = F->u[1], uz = F->u[2];
    const float vx = F->v[0], vy = F->v[1], vz = F->v[2];
    const float nsg = F->inside ? -1.0f : 1.0f;
    for (int m = 0; m < M; m++) {
        float Dx = wx, Dy = wy, Dz = wz, tau0 = F->gl;
        if (persp) {
            float dx = wx + b->dX[m] * ux + dY * vx;
            float dy = wy + b->dX[m] * uy + dY * vy;
            float dz = wz + b->dX[m] * uz + dY * vz;
            float dl = sqrtf(dx * dx + dy * dy + dz * dz);
            Dx = dx / dl;
            Dy = dy / dl;
            Dz = dz / dl;
            tau0 = F->gl * dl;
        }
        float fx = F->LA[0] + b->fX[m] * ux + fY * vx;
        float fy = F->LA[1] + b->fX[m] * uy + fY * vy;
        float fz = F->LA[2] + b->fX[m] * uz + fY * vz;
        float bb = fx * Dx + fy * Dy + fz * Dz;
        float px = fx - bb * Dx, py = fy - bb * Dy, pz = fz - bb * Dz;
        float disc = 1.0f - (px * px + py * py + pz * pz);
        float sq = sqrtf(disc > 0.0f ? disc : 0.0f);
        float tn = tau0 - bb - sq, tf = tau0 - bb + sq;
        float sg = tn > 0.0f ? -1.0f : 1.0f;
        int h = (disc >= 0.0f) & ((tn > 0.0f) | (tf > 0.0f));
        float Px = px + sg * sq * Dx, Py = py + sg * sq * Dy, Pz = pz + sg * sq * Dz;
        b->Px[m] = Px;
        b->Py[m] = Py;
        b->Pz[m] = Pz;
        b->Nx[m] = nsg * Px;
        b->Ny[m] = nsg * Py;
        b->Nz[m] = nsg * Pz;
        b->Vx[m] = localv ? -Dx : F->Vinf[0];
        b->Vy[m] = localv ? -Dy : F->Vinf[1];
        b->Vz[m] = localv ? -Dz : F->Vinf[2];
        b->hit[m] = h ? 1.0f : 0.0f;
        b->I0[m] = F->base[0];
        b->I1[m] = F->base[1];
        b->I2[m] = F->base[2];
    }
}

PHONG__CLONES
static void f_geometry(const struct phong__fctx *F, struct fbatch *b, int M, float dY, float fY)
{
    if (F->persp && F->localv) f_geometry_body(F, b, M, dY, fY, 1, 1);
    else if (F->persp) f_geometry_body(F, b, M, dY, fY, 1, 0);
    else f_geometry_body(F, b, M, dY, fY, 0, 0);
}

/* spec: 0 none, 1 s^0 = 1, 2 Phong, 3 Blinn-Phong. The flags are literal
 * constants at every call (f_light below), so the body has no branch left.
 * Without specular (spec 0, 1) the light is added in this one loop; with it
 * the loop stores the factors (G = ok * att * spot, FD = the diffuse factor,
 * FS = the specular factor before the power, OM = 1 - s) and f_light takes
 * the power in a second pass and adds the light in a third. */
static inline __attribute__((always_inline)) void
f_light_body(const struct phong__fctx *F, const struct phong__flight *l, struct fbatch *b, int M,
             const int type, const int cone, const int sexp, const int spec)
{
    const float expo = l->expo;
    (void)F;
    for (int m = 0; m < M; m++) {
        float Lx = l->L[0], Ly = l->L[1], Lz = l->L[2];
        float inv = 1.0f, spot = 1.0f;
        int ok = 1;
        if (type != 1) {
            float lx = l->pos[0] - b->Px[m], ly = l->pos[1] - b->Py[m], lz = l->pos[2] - b->Pz[m];
            float d2 = lx * lx + ly * ly + lz * lz;
            float d = sqrtf(d2);
            ok = d2 > 0.0f;
            float dd = ok ? d : 1.0f;
            Lx = lx / dd;
            Ly = ly / dd;
            Lz = lz / dd;
            float den = l->kc + l->kl * d + l->kq * d2;
            inv = den > 1e-30f ? 1.0f / den : 1e30f;
            if (type == 3 && cone) {
                float sx = Lx + l->S[0], sy = Ly + l->S[1], sz = Lz + l->S[2];
                float omc = 0.5f * (sx * sx + sy * sy + sz * sz); /* 1 - c */
                ok = ok & (omc <= l->cosc);
                if (sexp) spot = f_pow1m(omc, expo);
            }
        }
        float g = spot * inv;
        g = g < 1e30f ? g : 1e30f;
        g = ok ? g : 0.0f;
        float ndl = b->Nx[m] * Lx + b->Ny[m] * Ly + b->Nz[m] * Lz;
        int pos = ndl > 0.0f;
        ndl = ndl > 1.0f ? 1.0f : ndl;
        float fd = pos ? ndl * g : 0.0f;
        float fs = 0.0f;
        if (spec == 1) fs = pos ? g : 0.0f;
        if (spec == 0 || spec == 1) {
            b->I0[m] += l->wa[0] * g + l->wd[0] * fd + l->ws[0] * fs;
            b->I1[m] += l->wa[1] * g + l->wd[1] * fd + l->ws[1] * fs;
            b->I2[m] += l->wa[2] * g + l->wd[2] * fd + l->ws[2] * fs;
        } else {
            float omx;
            if (spec == 2) {
                float rx = 2.0f * ndl * b->Nx[m] - Lx - b->Vx[m];
                float ry = 2.0f * ndl * b->Ny[m] - Ly - b->Vy[m];
                float rz = 2.0f * ndl * b->Nz[m] - Lz - b->Vz[m];
                omx = 0.5f * (rx * rx + ry * ry + rz * rz);
            } else {
                float hx = Lx + b->Vx[m], hy = Ly + b->Vy[m], hz = Lz + b->Vz[m];
                float hl2 = hx * hx + hy * hy + hz * hz;
                float hl = sqrtf(hl2);
                float hd = hl2 > 0.0f ? hl : 1.0f;
                float ex = b->Nx[m] - hx / hd, ey = b->Ny[m] - hy / hd, ez = b->Nz[m] - hz / hd;
                omx = hl2 > 0.0f ? 0.5f * (ex * ex + ey * ey + ez * ez) : 1.0f;
            }
            b->G[m] = g;
            b->FD[m] = fd;
            b->FS[m] = pos ? g : 0.0f;
            b->OM[m] = omx > 1.0f ? 1.0f : omx;
        }
    }
}

/* PW = (1 - OM)^n for an integer n in [1, 2^20], by binary powering in
 * double: s = 1 - OM is exact to 1e-16, and the k-th power's rounding adds
 * at most (n - 1) 2^-53 relative (< 1.2e-10 here), far below the float
 * rounding of the result (6e-8). After each step (a square, times s when the
 * bit is set) values below 1e-100 are flushed to 0: a square of a flushed
 * value is >= 1e-200 and s is 0 or >= 2^-24, so no product is ever
 * subnormal (slow), and a true value under 1e-100 gives float 0 either way.
 * Eight lanes at a time stay in registers across the bits. */
typedef double f_v4d __attribute__((vector_size(32)));
typedef long long f_v4l __attribute__((vector_size(32)));

/* lanes of y below lim become +0 (a macro: a 32-byte vector may not cross a
 * function boundary in the default, non-AVX ABI) */
#define F_FLUSH(y, lim) ((f_v4d)((f_v4l)(y) & (f_v4l)((y) >= (lim))))

PHONG__CLONES
static void f_ipow(struct fbatch *b, int M, uint32_t n)
{
    int top = 31;
    while (!(n >> top & 1u)) top--;
    for (int m = M; m < FBATCH && (m & 7); m++) b->OM[m] = 1.0f; /* the last group's padding */
    const f_v4d one = {1, 1, 1, 1}, tiny = {1e-100, 1e-100, 1e-100, 1e-100};
    for (int m0 = 0; m0 < M; m0 += 8) {
        const float *om = b->OM + m0;
        f_v4d s0 = one - (f_v4d){(double)om[0], (double)om[1], (double)om[2], (double)om[3]};
        f_v4d s1 = one - (f_v4d){(double)om[4], (double)om[5], (double)om[6], (double)om[7]};
        f_v4d a0 = s0, a1 = s1;
        if (n <= 40) {
            /* s is 0 or >= 2^-24, so every partial power s^k, k <= n <= 40,
             * is 0 or >= 2^-960: never subnormal, no flush needed */
            for (int bit = top - 1; bit >= 0; bit--) {
                a0 = a0 * a0;
                a1 = a1 * a1;
                if (n >> bit & 1u) {
                    a0 = a0 * s0;
                    a1 = a1 * s1;
                }
            }
        } else {
            for (int bit = top - 1; bit >= 0; bit--) {
                a0 = a0 * a0;
                a1 = a1 * a1;
                if (n >> bit & 1u) {
                    a0 = a0 * s0;
                    a1 = a1 * s1;
                }
                a0 = F_FLUSH(a0, tiny);
                a1 = F_FLUSH(a1, tiny);
            }
        }
        /* a true value under 1e-40 is float 0 (no subnormal float either) */
        const f_v4d lim = {1e-40, 1e-40, 1e-40, 1e-40};
        a0 = F_FLUSH(a0, lim);
        a1 = F_FLUSH(a1, lim);
        float *pw = b->PW + m0;
        for (int u = 0; u < 4; u++) {
            pw[u] = (float)a0[u];
            pw[u + 4] = (float)a1[u];
        }
    }
}

/* PW = (1 - OM)^n for a real n >= 1 (the polynomial log and exp) */
PHONG__CLONES
static void f_rpow(struct fbatch *b, int M, float n)
{
    for (int m = 0; m < M; m++) b->PW[m] = f_pow1m(b->OM[m], n);
}

PHONG__CLONES
static void f_light_add(const struct phong__flight *l, struct fbatch *b, int M)
{
    for (int m = 0; m < M; m++) {
        float g = b->G[m], fd = b->FD[m], fs = b->PW[m] * b->FS[m];
        b->I0[m] += l->wa[0] * g + l->wd[0] * fd + l->ws[0] * fs;
        b->I1[m] += l->wa[1] * g + l->wd[1] * fd + l->ws[1] * fs;
        b->I2[m] += l->wa[2] * g + l->wd[2] * fd + l->ws[2] * fs;
    }
}

#define F_SPEC(T, C, E)                                                                            \
    do {                                                                                           \
        if (spec == 0) f_light_body(F, l, b, M, T, C, E, 0);                                       \
        else if (spec == 1) f_light_body(F, l, b, M, T, C, E, 1);                                  \
        else if (spec == 2) f_light_body(F, l, b, M, T, C, E, 2);                                  \
        else f_light_body(F, l, b, M, T, C, E, 3);                                                 \
    } while (0)

PHONG__CLONES
static void f_light_geom(const struct phong__fctx *F, const struct phong__flight *l, struct fbatch *b, int M,
                         int spec)
{
    if (l->type == 1) F_SPEC(1, 0, 0);
    else if (l->type == 2) F_SPEC(2, 0, 0);
    else if (!l->cone) F_SPEC(3, 0, 0);
    else if (l->expo == 0.0f) F_SPEC(3, 1, 0);
    else F_SPEC(3, 1, 1);
}

static void f_light(const struct phong__fctx *F, const struct phong__flight *l, struct fbatch *b, int M)
{
    int spec = !l->has_s ? 0 : F->shin == 0.0f ? 1 : F->blinn ? 3 : 2;
    f_light_geom(F, l, b, M, spec);
    if (spec < 2) return;
    if (F->ishin) f_ipow(b, M, F->ishin);
    else f_rpow(b, M, F->shin);
    f_light_add(l, b, M);
}

PHONG__CLONES
static void f_clamp(struct fbatch *b, int M)
{
    for (int m = 0; m < M; m++) {
        float h = b->hit[m];
        float a = b->I0[m], c = b->I1[m], d = b->I2[m];
        a = a > 1.0f ? 1.0f : (a > 0.0f ? a : 0.0f);
        c = c > 1.0f ? 1.0f : (c > 0.0f ? c : 0.0f);
        d = d > 1.0f ? 1.0f : (d > 0.0f ? d : 0.0f);
        b->I0[m] = h > 0.0f ? a : 0.0f;
        b->I1[m] = h > 0.0f ? c : 0.0f;
        b->I2[m] = h > 0.0f ? d : 0.0f;
    }
}

/* Test hooks (tests/unit/test_phong.c): (1 - omx)^n as the float path
 * computes it, by binary powering (integer n in [1, 2^20]) or by the
 * polynomial log and exp (any n >= 1). */
float phong__test_pow_float(float omx, double n)
{
    struct fbatch bb, *b = &bb;
    memset(b, 0, sizeof bb);
    b->OM[0] = omx > 1.0f ? 1.0f : omx;
    if (n >= 1 && n <= 1048576 && n == floor(n)) f_ipow(b, 1, (uint32_t)n);
    else f_rpow(b, 1, (float)n);
    return b->PW[0];
}

/* The screen offsets of a one-sample batch from column ia: the same
 * operations as phong__X (2 (i + 0.5) / W - 1, times sx), so the same bits,
 * with the loop invariants hoisted so that the loop vectorises. */
PHONG__CLONES
static void f_offsets1(struct fbatch *b, int M, uint32_t ia, double W, double sxs, double gr)
{
    for (int m = 0; m < M; m++) {
        double X = (2 * ((double)(ia + (uint32_t)m) + 0.5) / W - 1) * sxs;
        b->dX[m] = (float)X;
        b->fX[m] = (float)(X * gr);
    }
}

/* The 8-bit codes of a one-sample batch (clamped here as f_clamp does), the
 * background's where a sample missed: exactly phong__encode of (double) I.
 * Linear: a float times 255 is exact in double (24 + 8 bits), and so is
 * adding 0.5 (below 2^9, with ulp >= 2^-32 > the value's ulp / 2 where it
 * matters), so the truncation is the round half up of the exact product,
 * phong_quantize's value. sRGB: the threshold table, in float. */
PHONG__CLONES
static void f_codes(const struct phong__out *o, struct fbatch *b, int M)
{
    const float *I[3] = {b->I0, b->I1, b->I2};
    if (!o->srgb) {
        for (int c = 0; c < 3; c++) {
            const float *v = I[c];
            uint8_t *q = b->Q[c];
            const int bg = (int)o->bgq[c];
            for (int m = 0; m < M; m++) {
                float f = v[m] > 1.0f ? 1.0f : (v[m] > 0.0f ? v[m] : 0.0f);
                int code = (int)((double)f * 255.0 + 0.5);
                q[m] = (uint8_t)(b->hit[m] > 0.0f ? code : bg);
            }
        }
        return;
    }
    const struct phong__enc8 *t = o->t8;
    for (int c = 0; c < 3; c++) {
        const float *v = I[c];
        uint8_t *q = b->Q[c];
        const uint32_t bg = o->bgq[c];
        for (int m = 0; m < M; m++) {
            float f = v[m] > 1.0f ? 1.0f : (v[m] > 0.0f ? v[m] : 0.0f);
            uint32_t k = t->start[(uint32_t)(f * (float)PHONG__ENC8_BUCKETS)];
            k += f >= t->fthr[k + 1];
            q[m] = (uint8_t)(b->hit[m] > 0.0f ? k : bg);
        }
    }
}

uint64_t phong__render_row_float(const void *fctx, const struct phong__ctx *x,
                                 const struct phong__out *o, uint32_t j, uint32_t c0, uint32_t c1,
                                 void *row)
{
    const struct phong__fctx *F = fctx;
    const struct phong_image *im = &x->s->image;
    uint32_t k = im->samples, rx = im->region[0];
    uint32_t chp = FBATCH / k; /* pixels per batch */
    struct fbatch b;
    double sum[FBATCH][3];
    unsigned nh[FBATCH];
    double gr = x->persp ? x->glen / x->r : 1 / x->r;
    uint8_t *row8 = row;
    const unsigned ch = o->ch;
    uint64_t shaded = 0;
    for (uint32_t ia = c0; ia < c1; ia += chp) {
        uint32_t ib = ia + chp < c1 ? ia + chp : c1;
        uint32_t np = ib - ia;
        int M = (int)(np * k);
        if (k == 1) {
            /* one sample per pixel: the pixel is the sample (or the
             * background), encoded straight from the batch; the same value
             * phong__finish_pixel would form ((I + 0 * bg) / 1 = I) */
            double Y = phong__Y(x, j, 0);
            f_offsets1(&b, M, ia, (double)im->width, x->sx, gr);
            f_geometry(F, &b, M, (float)Y, (float)(Y * gr));
            for (int l = 0; l < F->nl; l++) f_light(F, &F->l[l], &b, M);
            f_codes(o, &b, M);
            uint8_t *p = row8 + (size_t)(ia - rx) * ch;
            if (ch == 3) {
                for (int m = 0; m < M; m++, p += 3) {
                    p[0] = b.Q[0][m];
                    p[1] = b.Q[1][m];
                    p[2] = b.Q[2][m];
                }
            } else {
                for (int m = 0; m < M; m++, p += 4) {
                    p[0] = b.Q[0][m];
                    p[1] = b.Q[1][m];
                    p[2] = b.Q[2][m];
                    p[3] = b.hit[m] > 0.0f ? 255 : 0;
                }
            }
            shaded += np;
            continue;
        }
        memset(sum, 0, sizeof(double) * 3 * np);
        memset(nh, 0, sizeof(unsigned) * np);
        double sxp[16], W = (double)im->width;
        for (uint32_t p = 0; p < k && p < 16; p++) sxp[p] = (p + 0.5) / k;
        for (uint32_t q = 0; q < k; q++) {
            double Y = phong__Y(x, j, q);
            for (uint32_t pp = 0, m = 0; pp < np; pp++)
                for (uint32_t p = 0; p < k; p++, m++) {
                    /* screen offsets in double, then float: the anchor's
                     * lateral offset is formed before the rounding to float;
                     * phong__X's operations, with (p + 0.5) / k hoisted */
                    double X = (2 * ((double)(ia + pp) + sxp[p]) / W - 1) * x->sx;
                    b.dX[m] = (float)X;
                    b.fX[m] = (float)(X * gr);
                }
            f_geometry(F, &b, M, (float)Y, (float)(Y * gr));
            for (int l = 0; l < F->nl; l++) f_light(F, &F->l[l], &b, M);
            f_clamp(&b, M);
            /* branch-free: f_clamp zeroed the missing samples, and adding +0
             * to a non-negative sum changes no bit */
            for (uint32_t pp = 0, m = 0; pp < np; pp++)
                for (uint32_t p = 0; p < k; p++, m++) {
                    nh[pp] += b.hit[m] > 0.0f;
                    sum[pp][0] += (double)b.I0[m];
                    sum[pp][1] += (double)b.I1[m];
                    sum[pp][2] += (double)b.I2[m];
                }
        }
        for (uint32_t pp = 0; pp < np; pp++) {
            phong__finish_pixel(o, row, ia + pp - rx, sum[pp], nh[pp]);
            shaded++;
        }
    }
    return shaded;
}
