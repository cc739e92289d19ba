/* phong_float.c -- the FLOAT image path's kernel, and the range it holds the
 * bound in (phong__fctx_init, which phong_choose_path asks).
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
 * (f_codes), else the means go through phong__finish_pixel.
 * The loops are compiled for AVX-512, AVX2 and baseline x86-64
 * (target_clones; the same IEEE operations, so the same bits, on each).
 *
 * The codes are the DOUBLE path's, bit for bit: each sample carries a bound
 * on its float error (f_light_err), and a pixel whose code could depend on
 * it (a value within the bound of a rounding threshold, a ray at the
 * silhouette, a cone or terminator decision too close to call: a small
 * fraction of the covered pixels, larger with many lights) is rendered
 * again by the DOUBLE path after its batch is
 * written: the kernel lists the row's flagged pixels (struct
 * phong__fallback) and the dispatcher (phong.c) has them shaded as gathered
 * DOUBLE batches, a batch lane each. The kernel itself calls only the shared
 * shading and colour code.
 * With k x k samples the batch holds sample (pixel, column sample p) at
 * entry p np + pixel, so that the per-pixel sums (in double, in
 * phong__finish_pixel's order) and the codes of the means vectorise.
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
#include "core/phong_float.h"

#include <math.h>
#include <string.h>

/* samples per batch, ~30 KB of stack: long enough to amortise each loop's
 * per-light set-up, short enough for the batch to stay in L1 */
#define FBATCH 256
/* a batch's pixels (at most FBATCH) always fit into an empty fallback list */
_Static_assert(PHONG__FALLBACK_MAX >= FBATCH, "a float batch fits into the fallback list");

/* The certified fallback (f_light_err below): a sample whose ray passes
 * within |disc| < FB_EDGE of the silhouette (disc = 1 - |p|^2, a few u of
 * error in float, so FB_EDGE is a wide band around it), or whose cone test
 * (1 - c against 1 - cos(cutoff)) or terminator test (n.l > 0, which cuts
 * the specular term off) is within FB_JUMP (1 + 1 / |N.D|) of its switch
 * (float error a few u (1 + 1 / |N.D|), u = 2^-24; FB_JUMP is 1024 u), is
 * decided by the DOUBLE path; and so is any code within FB_SAFETY u times
 * the sample's error scale of a rounding threshold. */
#define FB_EDGE 0x1p-12f
#define FB_EDGE_SQ 0x1p-6f /* sqrt(FB_EDGE): the same band, on |N.D| */
#define FB_JUMP 0x1p-14f
#define FB_SAFETY 24.0
/* integer spot exponents up to this are taken by binary powering in double
 * (f_light_body: a fixed six bits, cheaper than the polynomial log and exp,
 * and exact to double rounding), the rest by the polynomials */
#define F_SPOT_IPOW 40
/* the error of a difference of unit vectors (R - V, N - H, L + S), in u */
#define FB_DIFF 4.0f
/* the relative error of the polynomial pow (f_pow1m: f_log1m, f_exp), in u */
#define FB_POLY 8.0f

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define PHONG__CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define PHONG__CLONES
#endif

static int in_range(double v, double lo, double hi)
{
    return v == 0 || (v >= lo && v <= hi);
}

/* The camera and the material's gate: true where float's ranges hold the
 * bound for the view (look_at near the sphere, the eye off its surface, the
 * distances and the shininess within float's reach). */
static bool fctx_view_ok(const struct phong__ctx *x)
{
    const struct phong_scene *s = x->s;
    double r = x->r;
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
    double n = s->material.shininess;
    return !spec || n == 0 || (n >= 1 && n <= 1e5);
}

/* One light's float constants, in units of r; false where the light is
 * outside the float range (a weight, distance, attenuation, cone or
 * exponent float cannot hold to the bound). */
static bool fctx_light(const struct phong__ctx *x, const struct phong__light *l, struct phong__flight *o)
{
    const struct phong_material *m = &x->s->material;
    const struct phong_light *L = l->src;
    double r = x->r;
    o->type = l->type;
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
    if (o->type != PHONG_LIGHT_DIRECTIONAL) {
        double pl = sqrt(l->pos[0] * l->pos[0] + l->pos[1] * l->pos[1] + l->pos[2] * l->pos[2]);
        if (!(pl <= 1e6 * r)) return false;
        double kl = l->kl * r, kq = l->kq * r * r;
        if (!in_range(l->kc, 1e-12, 1e12) || !in_range(kl, 1e-12, 1e12) || !in_range(kq, 1e-12, 1e12))
            return false;
        o->kc = (float)l->kc;
        o->kl = (float)kl;
        o->kq = (float)kq;
    }
    if (o->type == PHONG_LIGHT_SPOT) {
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
    return true;
}

bool phong__fctx_init(const struct phong__ctx *x, struct phong__fctx *f)
{
    const struct phong_material *m = &x->s->material;
    double r = x->r;
    memset(f, 0, sizeof *f);
    if (!fctx_view_ok(x)) return false;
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
    for (int i = 0; i < x->nfast; i++)
        if (!fctx_light(x, &x->lc[i], &f->l[i])) return false;
    return true;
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
    /* the certified fallback (f_light_err): SQ = sqrt(disc) = |N.D| where
     * disc = 1 - |p|^2 >= 0, else disc (< 0); J nonzero where a cone or
     * terminator decision is too close to call; E the sample's error scale
     * beyond the scene's e0, in units of 2^-24 (J and E only with such
     * lights, px) */
    float SQ[FBATCH], J[FBATCH], E[FBATCH];
    uint8_t FB[FBATCH]; /* k == 1: the pixel is re-rendered by the DOUBLE path */
    /* one light's per-sample factors between the passes of f_light */
    float G[FBATCH], FD[FBATCH], FS[FBATCH], OM[FBATCH], PW[FBATCH];
    float DA[FBATCH]; /* the error growth of 1 - s's vector (Blinn-Phong's H) */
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
        b->SQ[m] = disc >= 0.0f ? sq : disc;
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

/* The spot's (1 - omc)^expo, and in *psi the relative error scale of that
 * power (f_light_err). sexp 2: an integer exponent n <= F_SPOT_IPOW (iexp),
 * by binary powering of s = 1 - omc in double (as f_ipow: s exact, the
 * powers' rounding ~(n - 1) 2^-53, far below the polynomial's FB_POLY u), a
 * fixed six bits so the loop vectorises; s is 0 or >= 2^-24, so no partial
 * power (at most s^32, then s^40) is subnormal, and a result under 1e-40 is
 * flushed to float 0 as f_ipow does. */
static inline __attribute__((always_inline)) float
f_spot_power(float omc, float expo, uint32_t iexp, const int sexp, float *psi)
{
    float spot;
    if (sexp == 2) {
        double sd = 1.0 - (double)(omc > 1.0f ? 1.0f : omc), pa = 1.0, pp = sd;
        for (int bit = 0; bit < 6; bit++) {
            pa = (iexp >> bit & 1u) ? pa * pp : pa;
            if (bit < 5) pp = pp * pp;
        }
        spot = pa >= 1e-40 ? (float)pa : 0.0f;
    } else {
        spot = f_pow1m(omc, expo);
    }
    float c1 = 1.0f - omc;
    *psi = FB_DIFF * expo * (sqrtf(2.0f * omc) + omc) / (c1 > 0x1p-24f ? c1 : 0x1p-24f);
    return spot;
}

/* The light as seen from sample m: its direction into L, and the factor
 * g = ok * att * spot it returns (clamped to 1e30). *jump: the sample is
 * near the cone's edge; *psi: the spot power's error scale. sqa = |N.D|. */
static inline __attribute__((always_inline)) float
f_light_reach(const struct phong__flight *l, const struct fbatch *b, int m, float sqa,
              uint32_t iexp, const enum phong_light_type type, const int cone, const int sexp,
              float L[3], int *jump, float *psi)
{
    float inv = 1.0f, spot = 1.0f;
    int ok = 1;
    L[0] = l->L[0];
    L[1] = l->L[1];
    L[2] = l->L[2];
    if (type != PHONG_LIGHT_DIRECTIONAL) {
        float lx = l->pos[0] - b->Px[m], ly = l->pos[1] - b->Py[m], lz = l->pos[2] - b->Pz[m];
        float d2 = lx * lx + ly * ly + lz * lz;
        float d = sqrtf(d2);
        ok = d2 > 0.0f;
        float dd = ok ? d : 1.0f;
        L[0] = lx / dd;
        L[1] = ly / dd;
        L[2] = lz / dd;
        float den = l->kc + l->kl * d + l->kq * d2;
        inv = den > 1e-30f ? 1.0f / den : 1e30f;
        if (type == PHONG_LIGHT_SPOT && cone) {
            float sx = L[0] + l->S[0], sy = L[1] + l->S[1], sz = L[2] + l->S[2];
            float omc = 0.5f * (sx * sx + sy * sy + sz * sz); /* 1 - c */
            ok = ok & (omc <= l->cosc);
            float dc = omc - l->cosc;
            dc = dc >= 0.0f ? dc : -dc;
            *jump = dc * sqa < FB_JUMP * (sqa + 1.0f);
            if (sexp) spot = f_spot_power(omc, l->expo, iexp, sexp, psi);
        }
    }
    float g = spot * inv;
    g = g < 1e30f ? g : 1e30f;
    return ok ? g : 0.0f;
}

/* 1 - s for the specular term of sample m (spec 2: Phong's R.V, 3:
 * Blinn-Phong's N.H), and in *da the growth of L's and V's errors. */
static inline __attribute__((always_inline)) float
f_spec_om(const struct fbatch *b, int m, float ndl, const float L[3], const int spec, float *da)
{
    *da = 1.0f;
    if (spec == 2) {
        float rx = 2.0f * ndl * b->Nx[m] - L[0] - b->Vx[m];
        float ry = 2.0f * ndl * b->Ny[m] - L[1] - b->Vy[m];
        float rz = 2.0f * ndl * b->Nz[m] - L[2] - b->Vz[m];
        return 0.5f * (rx * rx + ry * ry + rz * rz);
    }
    float hx = L[0] + b->Vx[m], hy = L[1] + b->Vy[m], hz = L[2] + b->Vz[m];
    float hl2 = hx * hx + hy * hy + hz * hz;
    float hl = sqrtf(hl2);
    float hd = hl2 > 0.0f ? hl : 1.0f;
    float ex = b->Nx[m] - hx / hd, ey = b->Ny[m] - hy / hd, ez = b->Nz[m] - hz / hd;
    /* H = (L + V) / |L + V|: L's and V's errors grow by 1 / |L + V| */
    *da = (hd + 2.0f) / hd;
    return hl2 > 0.0f ? 0.5f * (ex * ex + ey * ey + ez * ez) : 1.0f;
}

/* spec: 0 none, 1 s^0 = 1, 2 Phong, 3 Blinn-Phong. The flags are literal
 * constants at every call (f_light below), so the body has no branch left.
 * Without specular (spec 0, 1) the light is added in this one loop; with it
 * the loop stores the factors (G = ok * att * spot, FD = the diffuse factor,
 * FS = the specular factor before the power, OM = 1 - s) and f_light takes
 * the power in a second pass and adds the light in a third. */
static inline __attribute__((always_inline)) void
f_light_body(const struct phong__fctx *F, const struct phong__flight *l, struct fbatch *b, int M,
             float we, const enum phong_light_type type, const int cone, const int sexp,
             const int spec)
{
    const uint32_t iexp = sexp == 2 ? (uint32_t)l->expo : 0;
    (void)F;
    for (int m = 0; m < M; m++) {
        float L[3], psi = 0.0f;
        int jump = 0;
        /* |N.D|: the decisions' error grows as 1 / |N.D| (f_light_err) */
        float sqa = (spec || cone) ? (b->SQ[m] > 0.0f ? b->SQ[m] : 0.0f) : 0.0f;
        float g = f_light_reach(l, b, m, sqa, iexp, type, cone, sexp, L, &jump, &psi);
        if (sexp) b->E[m] += we * g * (1.0f + psi);
        float ndl = b->Nx[m] * L[0] + b->Ny[m] * L[1] + b->Nz[m] * L[2];
        int pos = ndl > 0.0f;
        if (spec) {
            /* the specular term is cut off at ndl = 0 (a jump) */
            float an = pos ? ndl : -ndl;
            jump = jump | (an * sqa < FB_JUMP * (sqa + 1.0f));
        }
        if (spec || cone) b->J[m] += jump ? 1.0f : 0.0f;
        ndl = ndl > 1.0f ? 1.0f : ndl;
        float fd = pos ? ndl * g : 0.0f;
        float fs = 0.0f;
        if (spec == 1) fs = pos ? g : 0.0f;
        if (spec == 0 || spec == 1) {
            b->I0[m] += l->wa[0] * g + l->wd[0] * fd + l->ws[0] * fs;
            b->I1[m] += l->wa[1] * g + l->wd[1] * fd + l->ws[1] * fs;
            b->I2[m] += l->wa[2] * g + l->wd[2] * fd + l->ws[2] * fs;
        } else {
            float da;
            float omx = f_spec_om(b, m, ndl, L, spec, &da);
            b->DA[m] = da;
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
static void f_light_add(const struct phong__flight *l, struct fbatch *b, int M, float wse, float n, float c0)
{
    for (int m = 0; m < M; m++) {
        float g = b->G[m], fd = b->FD[m], fs = b->PW[m] * b->FS[m];
        b->I0[m] += l->wa[0] * g + l->wd[0] * fd + l->ws[0] * fs;
        b->I1[m] += l->wa[1] * g + l->wd[1] * fd + l->ws[1] * fs;
        b->I2[m] += l->wa[2] * g + l->wd[2] * fd + l->ws[2] * fs;
        /* the term's error in u, per unit of ws g: its rounding and the
         * pow's own (c0 s^n: 1 for binary powering, FB_POLY for the
         * polynomials) plus s^n's error from 1 - s's (~ sqrt(2 (1 - s))
         * FB_DIFF u) and from the product n log s (~ n (1 - s) u relative):
         * s^n (c0 + FB_DIFF n (sqrt(2 (1 - s)) + (1 - s)) / s) (f_light_err) */
        float om = b->OM[m], s = 1.0f - om;
        float amp = (c0 + FB_DIFF * b->DA[m] * n * (sqrtf(2.0f * om) + om) / (s > 0x1p-24f ? s : 0x1p-24f)) * b->PW[m];
        b->E[m] += wse * b->FS[m] * amp;
    }
}

#define F_SPEC(T, C, E)                                                                            \
    do {                                                                                           \
        if (spec == 0) f_light_body(F, l, b, M, we, T, C, E, 0);                                   \
        else if (spec == 1) f_light_body(F, l, b, M, we, T, C, E, 1);                              \
        else if (spec == 2) f_light_body(F, l, b, M, we, T, C, E, 2);                              \
        else f_light_body(F, l, b, M, we, T, C, E, 3);                                             \
    } while (0)

PHONG__CLONES
static void f_light_geom(const struct phong__fctx *F, const struct phong__flight *l, struct fbatch *b, int M,
                         int spec, float we)
{
    const enum phong_light_type D = PHONG_LIGHT_DIRECTIONAL, P = PHONG_LIGHT_POINT, S = PHONG_LIGHT_SPOT;
    if (l->type == D) F_SPEC(D, 0, 0);
    else if (l->type == P) F_SPEC(P, 0, 0);
    else if (!l->cone) F_SPEC(S, 0, 0);
    else if (l->expo == 0.0f) F_SPEC(S, 1, 0);
    else if (l->expo <= F_SPOT_IPOW && l->expo == floorf(l->expo)) F_SPEC(S, 1, 2);
    else F_SPEC(S, 1, 1);
}

/* we, wse: the light's error weights (f_light_err) */
static void f_light(const struct phong__fctx *F, const struct phong__flight *l, struct fbatch *b, int M,
                    const float *err)
{
    int spec = !l->has_s ? 0 : F->shin == 0.0f ? 1 : F->blinn ? 3 : 2;
    f_light_geom(F, l, b, M, spec, err[0]);
    if (spec < 2) return;
    if (F->ishin) f_ipow(b, M, F->ishin);
    else f_rpow(b, M, F->shin);
    f_light_add(l, b, M, err[1], F->shin, F->ishin ? 1.0f : FB_POLY);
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
 * background's where a sample missed, and FB: whether the pixel goes to the
 * DOUBLE path. Where it does not, the code is phong__encode of (double) I
 * and of the DOUBLE path's value alike. Linear: below; sRGB: the threshold
 * table, in float. */
static inline __attribute__((always_inline)) void
f_codes_body(const struct phong__out *o, struct fbatch *b, int M, float delta, float e0, const int px)
{
    if (!o->srgb) {
        /* u = f * 255 in float is within 2^-17 of the exact product, 16
         * times below the margin's floor 2^-12 (in codes): where u's
         * distance to the nearest rounding boundary k + 1/2 clears the
         * margin, u's nearest integer (u + 2^23 - 2^23, rounded to nearest
         * and exact for u < 2^22) is the exact product's round half up,
         * phong_quantize's code; elsewhere the pixel falls back. With r =
         * u - round(u), the distance is 1/2 - |r|, and the margin dm (1 +
         * 1 / a) is tested as |r| a > a / 2 - dm (a + 1) (no division; a
         * NaN margin, from inf * 0 with a huge weight, falls back too). The
         * code is the low byte of u + 2^23. */
        const float d255 = delta * 255.0f;
        const uint8_t bg0 = (uint8_t)o->bgq[0], bg1 = (uint8_t)o->bgq[1], bg2 = (uint8_t)o->bgq[2];
        for (int m = 0; m < M; m++) {
            float dm = d255 * (px ? e0 + b->E[m] : e0);
            dm = !(dm < 0x1p-12f) ? dm : 0x1p-12f; /* NaN (inf * 0 of a huge weight) stays */
            float sv = b->SQ[m], a = sv > 0.0f ? sv : 0.0f;
            int edge = (sv > -FB_EDGE) & (sv < FB_EDGE_SQ), und = edge | (px && b->J[m] != 0.0f);
            float lim = und ? -1.0f : 0.5f * a - dm * (a + 1.0f);
            int hit = b->hit[m] > 0.0f, amb = 0;
#define F_CODE_LIN(I, Q, BG)                                                                       \
    do {                                                                                           \
        float f = I[m] > 1.0f ? 1.0f : (I[m] > 0.0f ? I[m] : 0.0f);                                \
        float u = f * 255.0f, sh = u + 0x1p23f;                                                    \
        float r = u - (sh - 0x1p23f);                                                              \
        r = r >= 0.0f ? r : -r;                                                                    \
        amb |= !(r * a <= lim);                                                                    \
        Q[m] = hit ? (uint8_t)f_float_to_bits(sh) : BG;                                            \
    } while (0)
            F_CODE_LIN(b->I0, b->Q[0], bg0);
            F_CODE_LIN(b->I1, b->Q[1], bg1);
            F_CODE_LIN(b->I2, b->Q[2], bg2);
#undef F_CODE_LIN
            b->FB[m] = (uint8_t)(hit ? amb : edge);
        }
        return;
    }
    const struct phong__enc8 *t = o->t8;
    const uint8_t bg0 = (uint8_t)o->bgq[0], bg1 = (uint8_t)o->bgq[1], bg2 = (uint8_t)o->bgq[2];
    for (int m = 0; m < M; m++) {
        float dm = delta * (px ? e0 + b->E[m] : e0);
        dm = !(dm < 0x1p-20f) ? dm : 0x1p-20f; /* 16 ulps of 1 at least; NaN stays */
        float sv = b->SQ[m], a = sv > 0.0f ? sv : 0.0f;
        int edge = (sv > -FB_EDGE) & (sv < FB_EDGE_SQ), und = edge | (px && b->J[m] != 0.0f);
        float da = und ? HUGE_VALF : dm * (a + 1.0f);
        int hit = b->hit[m] > 0.0f, amb = 0;
        /* the distance to this code's thresholds (the float thresholds are
         * within an ulp of the exact ones), against dm (1 + 1 / a) */
#define F_CODE_SRGB(I, Q, BG)                                                                      \
    do {                                                                                           \
        float f = I[m] > 1.0f ? 1.0f : (I[m] > 0.0f ? I[m] : 0.0f);                                \
        uint32_t k = t->start[(uint32_t)(f * (float)PHONG__ENC8_BUCKETS)];                         \
        k += f >= t->fthr[k + 1];                                                                  \
        float lo = f - t->fthr[k], hi = t->fthr[k + 1] - f;                                        \
        float dist = lo < hi ? lo : hi;                                                            \
        amb |= hit & !(dist * a >= da);                                                            \
        Q[m] = hit ? (uint8_t)k : BG;                                                              \
    } while (0)
        F_CODE_SRGB(b->I0, b->Q[0], bg0);
        F_CODE_SRGB(b->I1, b->Q[1], bg1);
        F_CODE_SRGB(b->I2, b->Q[2], bg2);
#undef F_CODE_SRGB
        b->FB[m] = (uint8_t)(hit ? amb : edge);
    }
}

/* FB: whether the pixel goes to the DOUBLE path (a margin of delta times
 * the sample's error scale e0 + E, f_light_err, over its 1 / |N.D|) */
PHONG__CLONES
static void f_codes(const struct phong__out *o, struct fbatch *b, int M, float delta, float e0, int px)
{
    if (px) f_codes_body(o, b, M, delta, e0, 1);
    else f_codes_body(o, b, M, delta, e0, 0);
}

/* The certified fallback. Each sample carries an error scale e (in units of
 * u = 2^-24) bounding |float value - double value| / u of its clamped
 * colour: the largest base colour plus, per light, its largest weight
 * (wa + wd + ws over the channels, k L) times its factor g = att * spot,
 * each term's float error being a few u of its weight (sums, products,
 * sqrt, division, the polynomial pow), with the amplifications:
 * - a power x^n turns an absolute error d of 1 - x into n x^(n-1) d, and
 *   1 - x = |v|^2 / 2 for a difference v of unit vectors formed to FB_DIFF
 *   u, so d ~ sqrt(2 (1 - x)) FB_DIFF u: the specular term's scale is
 *   ws g x^n (c0 + FB_DIFF n (sqrt(2 om) + om) / x) (f_light_add: c0 the
 *   pow's own relative error, the om term that of n log x), and the spot's
 *   exponent puts the same factor on the light's whole g (f_light_body's
 *   psi); Blinn-Phong's H = (L + V) / |L + V| multiplies the vector's
 *   error by 1 + 2 / |L + V| (DA);
 * - L = (pos - P) / d carries P's error over d: a point or spot light
 *   d_min (in r) from the surface has its weights times 1 + 1 / d_min;
 * - P's error grows as 1 / |N.D| towards the silhouette: the bound is
 *   e (1 + 1 / |N.D|).
 * Lights with neither a power nor a per-sample decision (px = 0) take the
 * largest att over the sphere, per scene (e0); the others add E per sample.
 * The bound was calibrated per sample, clamped float against
 * phong__trace_double, on random float-range scenes (test_phong's
 * random_scene) and the bench scenes: FB_SAFETY is an order of magnitude
 * above the worst |float - double| / (u e (1 + 1 / |N.D|)) seen there. A
 * threshold within FB_SAFETY u e (1 + 1 / |N.D|) of a value sends its pixel
 * to the DOUBLE path, so every code is the DOUBLE path's (test_phong
 * compares the two images on random scenes). */
static float f_light_err(const struct phong__fctx *F, float err[][2], int *px)
{
    float e0 = 0.0f;
    for (int c = 0; c < 3; c++) e0 = e0 > F->base[c] ? e0 : F->base[c];
    *px = 0;
    for (int i = 0; i < F->nl; i++) {
        const struct phong__flight *l = &F->l[i];
        float wad = 0, ws = 0;
        for (int c = 0; c < 3; c++) {
            float t = l->wa[c] + l->wd[c];
            wad = wad > t ? wad : t;
            ws = ws > l->ws[c] ? ws : l->ws[c];
        }
        int sexp = l->type == PHONG_LIGHT_SPOT && l->cone && l->expo != 0.0f;
        int power = l->has_s && F->shin != 0.0f;
        /* with a power, the specular term's scale is per sample (f_light_add) */
        float we = wad + (l->has_s && !power ? ws : 0.0f);
        double g = 1, near = 1;
        if (l->type != PHONG_LIGHT_DIRECTIONAL) {
            /* the largest att over the sphere, den at the nearest point, d_min
             * away; and L = (pos - P) / d carries P's error over d (> 1 for
             * a light within 1 r of the surface) */
            double lx = (double)l->pos[0], ly = (double)l->pos[1], lz = (double)l->pos[2];
            double dmin = fabs(sqrt(lx * lx + ly * ly + lz * lz) - 1);
            double den = (double)l->kc + (double)l->kl * dmin + (double)l->kq * dmin * dmin;
            g = den > 1e-30 ? 1 / den : 1e30;
            near = dmin > 1e-30 ? 1 + 1 / dmin : 1e30;
        }
        err[i][0] = sexp ? (float)((double)we * near) : 0.0f;
        err[i][1] = power ? (float)((double)ws * near) : 0.0f;
        *px |= sexp | power | l->has_s | (l->type == PHONG_LIGHT_SPOT && l->cone);
        if (!sexp) e0 += (float)(g * (double)we * near);
    }
    return e0;
}

/* k > 1: the screen offsets of np pixels' k column samples from column
 * ia, sample (pixel pp, column sample p) at entry p np + pp (a sample's
 * value does not depend on its lane), the same for every sample row:
 * phong__X's operations in double with (p + 0.5) / k hoisted, then float
 * (the anchor's lateral offset is formed before the rounding to float). */
PHONG__CLONES
static void f_offsetsk(struct fbatch *b, uint32_t np, uint32_t k, uint32_t ia, const double *sxp, double W,
                       double sxs, double gr)
{
    for (uint32_t p = 0; p < k; p++) {
        const double sp = sxp[p];
        float *dX = b->dX + p * np, *fX = b->fX + p * np;
        for (int pp = 0; pp < (int)np; pp++) {
            double X = (2 * ((double)(ia + (uint32_t)pp) + sp) / W - 1) * sxs;
            dX[pp] = (float)X;
            fX[pp] = (float)(X * gr);
        }
    }
}

/* k > 1: per pixel, the sums of its hit samples' clamped colours, hits
 * and error scales */
struct fsums {
    double S[3][FBATCH], NH[FBATCH], ES[FBATCH];
};

/* One sample row of a batch (sample (pixel pp, column sample p) at entry p
 * np + pp) into the sums: each sample's colour clamped to [0, 1], and 0
 * where it missed (adding +0 to a sum >= +0 changes no bit, so no branch);
 * per pixel in phong__finish_pixel's order (q, then p). Its error scale
 * becomes e (1 + 1 / |N.D|), or inf where a decision is too close to call
 * (f_light_err). */
static inline __attribute__((always_inline)) void
f_clamp_acc_body(const struct fbatch *b, struct fsums *a, uint32_t np, uint32_t k, float e0, const int px)
{
    for (uint32_t p = 0; p < k; p++) {
        const uint32_t o0 = p * np;
        for (int pp = 0; pp < (int)np; pp++) {
            const int m = (int)o0 + pp;
            float h = b->hit[m];
            float r = b->I0[m], g = b->I1[m], bl = b->I2[m];
            r = r > 1.0f ? 1.0f : (r > 0.0f ? r : 0.0f);
            g = g > 1.0f ? 1.0f : (g > 0.0f ? g : 0.0f);
            bl = bl > 1.0f ? 1.0f : (bl > 0.0f ? bl : 0.0f);
            float sv = b->SQ[m];
            int und = ((sv > -FB_EDGE) & (sv < FB_EDGE_SQ)) | (px && b->J[m] != 0.0f);
            float e = px ? e0 + b->E[m] : e0;
            float sq = sv > FB_EDGE_SQ ? sv : FB_EDGE_SQ;
            float es = und ? HUGE_VALF : h > 0.0f ? e + e / sq : 0.0f;
            /* h is 1 or 0: times h is the colour or +0 (as a product, not
             * a select, so that the compiler keeps the adds unmasked) */
            a->NH[pp] += (double)h;
            a->ES[pp] += (double)es;
            a->S[0][pp] += (double)(r * h);
            a->S[1][pp] += (double)(g * h);
            a->S[2][pp] += (double)(bl * h);
        }
    }
}

PHONG__CLONES
static void f_clamp_acc(const struct fbatch *b, struct fsums *a, uint32_t np, uint32_t k, float e0, int px)
{
    if (px) f_clamp_acc_body(b, a, np, k, e0, 1);
    else f_clamp_acc_body(b, a, np, k, e0, 0);
}

/* k > 1: the codes of the pixel means as phong__finish_pixel forms them,
 * into Q, and FB: whether the pixel goes to the DOUBLE path (a mean within
 * err of a rounding threshold, err the samples' error scales summed over
 * the count the sum is divided by; or ES inf: a sample, hit or not, at the
 * silhouette or a decision too close to call, f_clamp).
 * Linear: u = v * 255 in double is within 2^-46 of the exact product, so
 * where u is more than 255 err + 2^-40 from every k + 1/2, the exact
 * product of v and of the DOUBLE path's mean (within err of v) round half
 * up to floor(u + 1/2) alike, phong_quantize's code (u + 1/2 is exact to
 * 2^-45, it cannot cross an integer): no table, so the loop vectorises.
 * sRGB: the distance to the code's thresholds in the table. */
static inline __attribute__((always_inline)) void
f_means_body(const struct phong__out *o, const struct fsums *a, struct fbatch *b, uint32_t np, double delta,
             const int alpha, const int srgb)
{
    const struct phong__enc8 *t = o->t8;
    const double kk = o->kk, rkk = 1 / kk;
    const double bg0 = o->bgc[0], bg1 = o->bgc[1], bg2 = o->bgc[2];
    for (int pp = 0; pp < (int)np; pp++) {
        double nh = a->NH[pp], es = a->ES[pp];
        int amb = es == HUGE_VAL;
        /* linear: the mean times a reciprocal (2 ulps from the quotient,
         * under 2^-44 in codes, inside the 2^-40 slack) */
        double rcp = alpha ? 1 / nh : rkk;
        double err = srgb ? delta * es / (alpha ? nh : kk) : delta * es * rcp;
        double marg = 255 * err + 0x1p-40;
        int hit = nh != 0;
#define F_MEAN(C, BG)                                                                              \
    do {                                                                                           \
        /* phong__finish_pixel's v: (kk - nhit) is exact in double */                              \
        double sc = alpha ? a->S[C][pp] : a->S[C][pp] + (kk - nh) * (BG);                          \
        double v = srgb ? sc / (alpha ? nh : kk) : sc * rcp;                                       \
        v = v > 0 ? v : 0.0;                                                                       \
        v = v > 1 ? 1.0 : v;                                                                       \
        if (srgb) {                                                                                \
            uint32_t q = t->start[(uint32_t)(v * PHONG__ENC8_BUCKETS)];                            \
            q += v >= t->thr[q + 1];                                                               \
            amb |= hit & !(v - t->thr[q] >= err && t->thr[q + 1] - v >= err);                      \
            b->Q[C][pp] = (uint8_t)q;                                                              \
        } else {                                                                                   \
            double u = v * 255, fl = floor(u + 0.5), r = fabs(u - fl);                             \
            amb |= hit & !(0.5 - r > marg);                                                        \
            b->Q[C][pp] = (uint8_t)(int32_t)fl;                                                    \
        }                                                                                          \
    } while (0)
        F_MEAN(0, bg0);
        F_MEAN(1, bg1);
        F_MEAN(2, bg2);
#undef F_MEAN
        b->FB[pp] = (uint8_t)amb;
    }
}

PHONG__CLONES
static void f_means(const struct phong__out *o, const struct fsums *a, struct fbatch *b, uint32_t np, double delta)
{
    if (o->srgb) {
        if (o->alpha) f_means_body(o, a, b, np, delta, 1, 1);
        else f_means_body(o, a, b, np, delta, 0, 1);
    } else {
        if (o->alpha) f_means_body(o, a, b, np, delta, 1, 0);
        else f_means_body(o, a, b, np, delta, 0, 0);
    }
}

/* One sample a pixel: the batch's codes are the pixels (alpha 255 on a
 * hit, 0 on a miss, whose codes are the background's). */
static void put_samples(const struct fbatch *b, int M, unsigned ch, uint8_t *p)
{
    if (ch == 3) {
        for (int m = 0; m < M; m++, p += 3) {
            p[0] = b->Q[0][m];
            p[1] = b->Q[1][m];
            p[2] = b->Q[2][m];
        }
        return;
    }
    for (int m = 0; m < M; m++, p += 4) {
        p[0] = b->Q[0][m];
        p[1] = b->Q[1][m];
        p[2] = b->Q[2][m];
        p[3] = b->hit[m] > 0.0f ? 255 : 0;
    }
}

/* The few pixels of the batch too close to call, listed for the DOUBLE
 * path (eight flags at a time: they are rare). */
static void list_fallbacks(const struct fbatch *b, int M, uint32_t ia, struct phong__fallback *fb)
{
    for (int m = 0; m < M;) {
        uint64_t w8;
        if (!(m & 7)) {
            memcpy(&w8, b->FB + m, sizeof w8);
            if (!w8) {
                m += 8;
                continue;
            }
        }
        if (b->FB[m]) fb->col[fb->n++] = ia + (uint32_t)m;
        m++;
    }
}

/* k x k samples a pixel: the np pixels' mean codes (the background where
 * none hits), their alpha codes, and the uncertified ones listed. */
static void put_means(const struct phong__out *o, const struct fbatch *b, const struct fsums *sums,
                      const uint8_t *acode, uint32_t np, uint32_t ia, uint8_t *p, struct phong__fallback *fb)
{
    const unsigned ch = o->ch;
    for (uint32_t pp = 0; pp < np; pp++, p += ch) {
        unsigned n = (unsigned)sums->NH[pp];
        int hit = n != 0;
        p[0] = hit ? b->Q[0][pp] : (uint8_t)o->bgq[0];
        p[1] = hit ? b->Q[1][pp] : (uint8_t)o->bgq[1];
        p[2] = hit ? b->Q[2][pp] : (uint8_t)o->bgq[2];
        if (ch == 4) p[3] = acode[n];
        if (b->FB[pp]) fb->col[fb->n++] = ia + pp;
    }
}

uint32_t phong__render_row_float(const struct phong__fctx *F, const struct phong__ctx *x,
                                 const struct phong__out *o, uint32_t j, uint32_t c0, uint32_t c1,
                                 void *row, struct phong__fallback *fb)
{
    const struct phong_image *im = &x->s->image;
    uint32_t k = im->samples, rx = im->region[0];
    uint32_t chp = FBATCH / k; /* pixels per batch */
    struct fbatch b;
    /* k > 1: per pixel, the sums of its hit samples' colours, hits and
     * error scales; the alpha code of each hit count (phong__finish_pixel's) */
    struct fsums sums;
    uint8_t acode[257];
    double sxp[16], W = (double)im->width;
    if (k > 1) {
        for (uint32_t p = 0; p < k; p++) sxp[p] = (p + 0.5) / k;
        for (uint32_t n = 0; n <= k * k; n++)
            acode[n] = n == 0 ? 0 : (uint8_t)phong__encode8(o->lin8, (double)n / o->kk);
    }
    /* per row: a few operations per light, against a row of pixels */
    float lerr[PHONG__MAXL][2];
    int px; /* per-sample error scales and decisions (E, J) */
    const float e0 = f_light_err(F, lerr, &px), delta = (float)(FB_SAFETY * 0x1p-24);
    memset(b.FB, 0, sizeof b.FB); /* the flags are scanned eight at a time */
    double gr = x->persp ? x->glen / x->r : 1 / x->r;
    uint8_t *row8 = row;
    const unsigned ch = o->ch;
    uint32_t ia;
    for (ia = c0; ia < c1; ia += chp) {
        uint32_t ib = ia + chp < c1 ? ia + chp : c1;
        uint32_t np = ib - ia;
        /* the batch's uncertified pixels must fit into the list: else the
         * caller renders those listed so far and calls again from ia */
        if (fb->n + np > PHONG__FALLBACK_MAX) break;
        int M = (int)(np * k);
        if (k == 1) {
            /* one sample per pixel: the pixel is the sample (or the
             * background), encoded straight from the batch; the same value
             * phong__finish_pixel would form ((I + 0 * bg) / 1 = I) */
            double Y = phong__Y(x, j, 0);
            f_offsets1(&b, M, ia, (double)im->width, x->sx, gr);
            f_geometry(F, &b, M, (float)Y, (float)(Y * gr));
            if (px) {
                memset(b.E, 0, sizeof(float) * (size_t)M);
                memset(b.J, 0, sizeof(float) * (size_t)M);
            }
            for (int l = 0; l < F->nl; l++) f_light(F, &F->l[l], &b, M, lerr[l]);
            f_codes(o, &b, M, delta, e0, px);
            put_samples(&b, M, ch, row8 + (size_t)(ia - rx) * ch);
            list_fallbacks(&b, M, ia, fb);
            continue;
        }
        for (int c = 0; c < 3; c++) memset(sums.S[c], 0, sizeof(double) * np);
        memset(sums.NH, 0, sizeof(double) * np);
        memset(sums.ES, 0, sizeof(double) * np);
        f_offsetsk(&b, np, k, ia, sxp, W, x->sx, gr);
        for (uint32_t q = 0; q < k; q++) {
            double Y = phong__Y(x, j, q);
            f_geometry(F, &b, M, (float)Y, (float)(Y * gr));
            if (px) {
                memset(b.E, 0, sizeof(float) * (size_t)M);
                memset(b.J, 0, sizeof(float) * (size_t)M);
            }
            for (int l = 0; l < F->nl; l++) f_light(F, &F->l[l], &b, M, lerr[l]);
            f_clamp_acc(&b, &sums, np, k, e0, px);
        }
        f_means(o, &sums, &b, np, (double)delta);
        put_means(o, &b, &sums, acode, np, ia, row8 + (size_t)(ia - rx) * ch, fb);
    }
    return ia < c1 ? ia : c1;
}
