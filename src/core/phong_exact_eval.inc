/* phong_exact_eval.inc -- the contract's formulas for one point, written once
 * over an arithmetic that carries a bound on every value's distance to the
 * exact value. Included by phong_exact.c twice: with the long double
 * arithmetic (prefix ld_) and with MPFR (prefix mp_). Not a header.
 *
 * The includer defines:
 *   NUM, CTX, LIGHT, SCENE     the types; G(name) the prefixed name
 *   INIT(C, x), CLEAR(x)       a NUM's life (no-ops for long double)
 *   and the operations G(set_d), G(set), G(add), G(sub), G(mul), G(div),
 *   G(sqrt), G(neg), G(half), G(max0), G(min1), G(sign), G(zero), G(pow1m),
 *   G(cosdeg) (phong_exact.c says what each guarantees); OWN_VEC 1 if it
 *   defines G(dot) and G(norm) itself.
 *
 * Every value v computed here is a NUM, the exact value lies within its
 * bound. The stable forms of phong_points.c are kept (1 - s from |R - V|^2
 * / 2, 1 - c from |L + S|^2 / 2): they equal the contract's formulas exactly
 * for unit vectors, and keep the bounds small where the plain forms cancel.
 * A decision (a branch of the formulas) is taken only where the bound shows
 * its side; otherwise C->undec is set and the threshold's side is taken, so
 * that at the last precision the point is evaluated as lying on it. The
 * contract lets a point within 1e-14 of a discontinuity take either side
 * (ndl, c - cos(cutoff), |L + V|, |O - C| - r relative to r): those
 * thresholds are moved by BAND = 1e-14 towards the side taken on them, so
 * that a point exactly on the contract's threshold (ndl = 0 from irrational
 * steps, which no precision can prove 0) is decided at once, never at the
 * last precision.
 */
#ifndef PHONG__EXACT_BAND
#define PHONG__EXACT_BAND 1e-14
#endif

/* the side of a decision: s (+1, -1) when known, else the threshold's side t */
static int G(decide)(CTX *C, int s, int t)
{
    if (s) return s;
    if (!C->cap) C->undec = 1;
    return t;
}

#if !OWN_VEC /* else the includer has its own G(dot) and G(norm) */
static void G(dot)(CTX *C, NUM *o, const NUM a[3], const NUM b[3])
{
    NUM t;
    INIT(C, t);
    G(mul)(C, o, &a[0], &b[0]);
    G(mul)(C, &t, &a[1], &b[1]);
    G(add)(C, o, o, &t);
    G(mul)(C, &t, &a[2], &b[2]);
    G(add)(C, o, o, &t);
    CLEAR(t);
}

/* out = x / |x|, len = |x|. Returns +1 when |x| > 0 is certain, 0 when x is
 * exactly 0 (out is then 0), -1 when neither is known (out has no bound). */
static int G(norm)(CTX *C, NUM out[3], NUM *len, const NUM x[3])
{
    G(dot)(C, len, x, x);
    G(sqrt)(C, len, len);
    if (G(zero)(len)) {
        for (int c = 0; c < 3; c++) G(set_d)(C, &out[c], 0);
        return 0;
    }
    for (int c = 0; c < 3; c++) G(div)(C, &out[c], &x[c], len);
    return G(sign)(len) > 0 ? 1 : -1;
}
#endif

/* a light's per-scene constants */
static void G(light_init)(CTX *C, LIGHT *o)
{
    (void)C;
    (void)o;
    for (int c = 0; c < 3; c++) {
        INIT(C, o->L[c]);
        INIT(C, o->pos[c]);
        INIT(C, o->S[c]);
        INIT(C, o->kla[c]);
        INIT(C, o->kld[c]);
        INIT(C, o->kls[c]);
    }
    INIT(C, o->cosc);
    INIT(C, o->kc);
    INIT(C, o->kl);
    INIT(C, o->kq);
}

static void G(light_clear)(LIGHT *o)
{
    (void)o;
    for (int c = 0; c < 3; c++) {
        CLEAR(o->L[c]);
        CLEAR(o->pos[c]);
        CLEAR(o->S[c]);
        CLEAR(o->kla[c]);
        CLEAR(o->kld[c]);
        CLEAR(o->kls[c]);
    }
    CLEAR(o->cosc);
    CLEAR(o->kc);
    CLEAR(o->kl);
    CLEAR(o->kq);
}

/* o (initialised) = the constants of light src of s */
static void G(light_prep)(CTX *C, const struct phong_scene *s, const struct phong_light *src, LIGHT *o)
{
    const struct phong_material *m = &s->material;
    NUM a, b, nd[3], len;
    INIT(C, a);
    INIT(C, b);
    INIT(C, len);
    for (int c = 0; c < 3; c++) INIT(C, nd[c]);
    o->src = src;
    o->spec = o->has_a = o->has_d = false;
    for (int c = 0; c < 3; c++) {
        /* which products are zero is exact on the doubles */
        o->spec = o->spec || (m->specular[c] != 0 && src->specular[c] != 0);
        o->has_a = o->has_a || (m->ambient[c] != 0 && src->ambient[c] != 0);
        o->has_d = o->has_d || (m->diffuse[c] != 0 && src->diffuse[c] != 0);
        G(set_d)(C, &a, src->position[c]);
        G(set_d)(C, &b, s->center[c]);
        G(sub)(C, &o->pos[c], &a, &b);
        G(set_d)(C, &a, m->ambient[c]);
        G(set_d)(C, &b, src->ambient[c]);
        G(mul)(C, &o->kla[c], &a, &b);
        G(set_d)(C, &a, m->diffuse[c]);
        G(set_d)(C, &b, src->diffuse[c]);
        G(mul)(C, &o->kld[c], &a, &b);
        G(set_d)(C, &a, m->specular[c]);
        G(set_d)(C, &b, src->specular[c]);
        G(mul)(C, &o->kls[c], &a, &b);
    }
    o->active = o->has_a || o->has_d || o->spec;
    G(set_d)(C, &o->kc, src->attenuation[0]);
    G(set_d)(C, &o->kl, src->attenuation[1]);
    G(set_d)(C, &o->kq, src->attenuation[2]);
    /* directions are non-zero doubles: their lengths are certainly > 0 */
    for (int c = 0; c < 3; c++) G(set_d)(C, &nd[c], -src->direction[c]);
    (void)G(norm)(C, o->L, &len, nd);
    for (int c = 0; c < 3; c++) G(neg)(&o->S[c], &o->L[c]);
    /* cos(90 deg) is exactly 0, cos(0) exactly 1 */
    if (src->cutoff == 90) G(set_d)(C, &o->cosc, 0);
    else if (src->cutoff == 0) G(set_d)(C, &o->cosc, 1);
    else G(cosdeg)(C, &o->cosc, src->cutoff);
    CLEAR(a);
    CLEAR(b);
    CLEAR(len);
    for (int c = 0; c < 3; c++) CLEAR(nd[c]);
}

/* The scene's constants: r, Ep = E - C, w, Vinf = -w, ambsum, eye_inside. */
static void G(scene_prep)(CTX *C, const struct phong_scene *s, SCENE *X)
{
    const struct phong_camera *cam = &s->camera;
    NUM a, b, g[3], len;
    INIT(C, a);
    INIT(C, b);
    INIT(C, len);
    for (int c = 0; c < 3; c++) INIT(C, g[c]);
    G(set_d)(C, &X->r, s->radius);
    for (int c = 0; c < 3; c++) {
        G(set_d)(C, &a, cam->eye[c]);
        G(set_d)(C, &b, s->center[c]);
        G(sub)(C, &X->Ep[c], &a, &b);
        G(set_d)(C, &b, cam->look_at[c]);
        G(sub)(C, &g[c], &b, &a);
    }
    (void)G(norm)(C, X->w, &len, g); /* look_at - eye is non-zero */
    for (int c = 0; c < 3; c++) G(neg)(&X->Vinf[c], &X->w[c]);
    X->persp = cam->projection == PHONG_PERSPECTIVE;
    X->localv = X->persp && s->local_viewer;
    X->blinn = s->specular_model == PHONG_MODEL_BLINN_PHONG;
    /* inside: |Ep|^2 - r^2 + BAND r^2 < 0 (0 when it cannot be told:
     * decided per point) */
    G(dot)(C, &a, X->Ep, X->Ep);
    G(mul)(C, &b, &X->r, &X->r);
    G(sub)(C, &a, &a, &b);
    G(set_d)(C, &g[0], PHONG__EXACT_BAND);
    G(mul)(C, &b, &b, &g[0]);
    G(add)(C, &a, &a, &b);
    X->eye_inside = !X->persp ? -1 : G(sign)(&a) < 0 ? 1 : G(sign)(&a) > 0 || G(zero)(&a) ? -1 : 0;
    X->shin = s->material.shininess;
    for (int c = 0; c < 3; c++) {
        G(set_d)(C, &X->ambsum[c], 0);
        for (size_t i = 0; i < s->nlights; i++) {
            const struct phong_light *L = &s->lights[i];
            if (L->type != PHONG_LIGHT_AMBIENT) continue;
            G(set_d)(C, &a, s->material.ambient[c]);
            G(set_d)(C, &b, L->color[c]);
            G(mul)(C, &a, &a, &b);
            G(add)(C, &X->ambsum[c], &X->ambsum[c], &a);
        }
    }
    CLEAR(a);
    CLEAR(b);
    CLEAR(len);
    for (int c = 0; c < 3; c++) CLEAR(g[c]);
}

/* One light's att * spot * (ambient, diffuse, specular) added to acc. V NULL:
 * no viewer direction (E = P), no specular term. */
static void G(light_at)(CTX *C, const SCENE *X, const LIGHT *ll, const NUM P[3], const NUM N[3],
                        const NUM *V, NUM acc[3][3])
{
    const struct phong_light *src = ll->src;
    NUM L[3], t3[3], d, den, spot, g, ndl, t, f, omx;
    for (int c = 0; c < 3; c++) {
        INIT(C, L[c]);
        INIT(C, t3[c]);
    }
    INIT(C, d);
    INIT(C, den);
    INIT(C, spot);
    INIT(C, g);
    INIT(C, ndl);
    INIT(C, t);
    INIT(C, f);
    INIT(C, omx);
    G(set_d)(C, &den, 1);
    G(set_d)(C, &spot, 1);
    if (src->type == PHONG_LIGHT_DIRECTIONAL) {
        for (int c = 0; c < 3; c++) G(set)(C, &L[c], &ll->L[c]);
    } else {
        for (int c = 0; c < 3; c++) G(sub)(C, &t3[c], &ll->pos[c], &P[c]);
        int nz = G(norm)(C, L, &d, t3);
        /* a light at d = 0 contributes nothing (the threshold's side) */
        if (nz == 0 || G(decide)(C, nz > 0 ? 1 : 0, -1) < 0) goto done;
        /* den = kc + (kl + kq d) d */
        G(mul)(C, &den, &ll->kq, &d);
        G(add)(C, &den, &den, &ll->kl);
        G(mul)(C, &den, &den, &d);
        G(add)(C, &den, &den, &ll->kc);
        if (src->type == PHONG_LIGHT_SPOT && src->cutoff != 180) {
            /* c = -L.S; c < cos(cutoff) is out of the cone (c = cos(cutoff)
             * is in it). At 90 degrees with an exponent the spot term is
             * continuous (c^e -> 0): pow1m gives 0 for 1 - c >= 1, no
             * decision is needed. */
            if (!(src->cutoff == 90 && src->exponent > 0)) {
                G(dot)(C, &t, L, ll->S);
                G(neg)(&t, &t);
                G(sub)(C, &t, &t, &ll->cosc);
                G(set_d)(C, &f, PHONG__EXACT_BAND); /* in the cone from c >= cos(cutoff) - BAND */
                G(add)(C, &t, &t, &f);
                if (G(decide)(C, G(sign)(&t) < 0 ? -1 : G(sign)(&t) > 0 || G(zero)(&t) ? 1 : 0, 1) < 0)
                    goto done;
            }
            if (src->exponent != 0) {
                for (int c = 0; c < 3; c++) G(add)(C, &t3[c], &L[c], &ll->S[c]);
                G(dot)(C, &omx, t3, t3);
                G(half)(C, &omx, &omx); /* 1 - c = |L + S|^2 / 2 */
                G(pow1m)(C, &spot, &omx, src->exponent);
            }
        }
    }
    G(div)(C, &g, &spot, &den); /* att * spot */
    if (ll->has_a)
        for (int c = 0; c < 3; c++) {
            G(mul)(C, &t, &ll->kla[c], &g);
            G(add)(C, &acc[0][c], &acc[0][c], &t);
        }
    G(dot)(C, &ndl, N, L);
    G(min1)(C, &ndl, &ndl); /* the exact N.L is at most 1 */
    bool spec = ll->spec && V;
    if (spec) {
        /* the specular term switches on at ndl > 0: a decision, taken at
         * ndl > BAND; ndl = BAND is the unlit side */
        G(set_d)(C, &f, PHONG__EXACT_BAND);
        G(sub)(C, &t, &ndl, &f);
        if (G(decide)(C, G(sign)(&t) > 0 ? 1 : G(sign)(&t) < 0 || G(zero)(&t) ? -1 : 0, -1) < 0)
            goto done;
    } else {
        /* max(0, ndl) is continuous: no decision */
        G(max0)(C, &ndl, &ndl);
    }
    if (ll->has_d) {
        G(mul)(C, &f, &ndl, &g);
        for (int c = 0; c < 3; c++) {
            G(mul)(C, &t, &ll->kld[c], &f);
            G(add)(C, &acc[1][c], &acc[1][c], &t);
        }
    }
    if (!spec) goto done;
    if (!X->blinn) {
        /* 1 - R.V = |2 ndl N - L - V|^2 / 2 */
        G(add)(C, &t, &ndl, &ndl);
        for (int c = 0; c < 3; c++) {
            G(mul)(C, &t3[c], &t, &N[c]);
            G(sub)(C, &t3[c], &t3[c], &L[c]);
            G(sub)(C, &t3[c], &t3[c], &V[c]);
        }
        G(dot)(C, &omx, t3, t3);
        G(half)(C, &omx, &omx);
    } else {
        NUM H[3];
        for (int c = 0; c < 3; c++) {
            INIT(C, H[c]);
            G(add)(C, &t3[c], &L[c], &V[c]);
        }
        int nz = G(norm)(C, H, &d, t3);
        /* s = 0 where |L + V| <= BAND (the threshold's side) */
        G(set_d)(C, &f, PHONG__EXACT_BAND);
        G(sub)(C, &t, &d, &f);
        int far = G(sign)(&t) > 0 ? 1 : G(sign)(&t) < 0 || G(zero)(&t) ? -1 : 0;
        if (nz == 0 || G(decide)(C, far, -1) < 0) {
            G(set_d)(C, &omx, 1);
        } else {
            for (int c = 0; c < 3; c++) G(sub)(C, &t3[c], &N[c], &H[c]);
            G(dot)(C, &omx, t3, t3);
            G(half)(C, &omx, &omx); /* 1 - N.H */
        }
        for (int c = 0; c < 3; c++) CLEAR(H[c]);
    }
    G(pow1m)(C, &f, &omx, X->shin);
    G(mul)(C, &f, &f, &g);
    for (int c = 0; c < 3; c++) {
        G(mul)(C, &t, &ll->kls[c], &f);
        G(add)(C, &acc[2][c], &acc[2][c], &t);
    }
done:
    for (int c = 0; c < 3; c++) {
        CLEAR(L[c]);
        CLEAR(t3[c]);
    }
    CLEAR(d);
    CLEAR(den);
    CLEAR(spot);
    CLEAR(g);
    CLEAR(ndl);
    CLEAR(t);
    CLEAR(f);
    CLEAR(omx);
}

/* The point p's values: out[0..3][c] the terms (emission, ambient, diffuse,
 * specular), out[4][c] their sum I (unclamped). lt: the prepared lights (the
 * first X->nl of them), or NULL to prepare every light here. */
static void G(point)(CTX *C, const struct phong_scene *s, const SCENE *X, const LIGHT *lt, size_t nlt,
                     const double p[3], NUM out[5][3])
{
    NUM a, b, len, dv[3], N0[3], P[3], N[3], V[3], acc[3][3];
    INIT(C, a);
    INIT(C, b);
    INIT(C, len);
    for (int c = 0; c < 3; c++) {
        INIT(C, dv[c]);
        INIT(C, N0[c]);
        INIT(C, P[c]);
        INIT(C, N[c]);
        INIT(C, V[c]);
        for (int k = 0; k < 3; k++) {
            INIT(C, acc[k][c]);
            G(set_d)(C, &acc[k][c], 0);
        }
    }
    for (int c = 0; c < 3; c++) {
        G(set_d)(C, &a, p[c]);
        G(set_d)(C, &b, s->center[c]);
        G(sub)(C, &dv[c], &a, &b);
    }
    (void)G(norm)(C, N0, &len, dv); /* p != C (the scene checks it) */
    for (int c = 0; c < 3; c++) G(mul)(C, &P[c], &X->r, &N0[c]); /* P - C = r norm(p - C) */
    int inside;
    if (X->persp) {
        inside = G(decide)(C, X->eye_inside, -1);
    } else {
        /* O = P - ((P - E).w) w, the foot of P on the eye's plane; inside
         * when |O - C|^2 < r^2 (|O - C| = r is the outside's side) */
        for (int c = 0; c < 3; c++) G(sub)(C, &V[c], &P[c], &X->Ep[c]);
        G(dot)(C, &a, V, X->w);
        for (int c = 0; c < 3; c++) {
            G(mul)(C, &b, &a, &X->w[c]);
            G(sub)(C, &V[c], &P[c], &b);
        }
        G(dot)(C, &a, V, V);
        G(mul)(C, &b, &X->r, &X->r);
        G(sub)(C, &a, &a, &b);
        /* inside from |O - C|^2 < r^2 (1 - BAND): |O - C| - r within BAND r */
        G(set_d)(C, &len, PHONG__EXACT_BAND);
        G(mul)(C, &b, &b, &len);
        G(add)(C, &a, &a, &b);
        inside = G(decide)(C, G(sign)(&a) < 0 ? 1 : G(sign)(&a) > 0 || G(zero)(&a) ? -1 : 0, -1);
    }
    for (int c = 0; c < 3; c++) {
        if (inside > 0) G(neg)(&N[c], &N0[c]);
        else G(set)(C, &N[c], &N0[c]);
    }
    const NUM *Vp = V;
    if (X->localv) {
        for (int c = 0; c < 3; c++) G(sub)(C, &dv[c], &X->Ep[c], &P[c]);
        int nz = G(norm)(C, V, &len, dv);
        /* E = P: no viewer direction, no specular term (1.1; the threshold's side) */
        if (nz == 0 || G(decide)(C, nz > 0 ? 1 : 0, -1) < 0) Vp = NULL;
    } else {
        for (int c = 0; c < 3; c++) G(set)(C, &V[c], &X->Vinf[c]);
    }
    for (size_t i = 0; i < s->nlights; i++) {
        const struct phong_light *src = &s->lights[i];
        if (src->type == PHONG_LIGHT_AMBIENT) continue;
        if (lt && i < nlt) {
            if (lt[i].active) G(light_at)(C, X, &lt[i], P, N, Vp, acc);
        } else {
            LIGHT one;
            G(light_init)(C, &one);
            G(light_prep)(C, s, src, &one);
            if (one.active) G(light_at)(C, X, &one, P, N, Vp, acc);
            G(light_clear)(&one);
        }
    }
    for (int c = 0; c < 3; c++) {
        G(set_d)(C, &out[0][c], s->material.emission[c]);
        G(add)(C, &out[1][c], &X->ambsum[c], &acc[0][c]);
        G(set)(C, &out[2][c], &acc[1][c]);
        G(set)(C, &out[3][c], &acc[2][c]);
        G(add)(C, &out[4][c], &out[0][c], &out[1][c]);
        G(add)(C, &out[4][c], &out[4][c], &out[2][c]);
        G(add)(C, &out[4][c], &out[4][c], &out[3][c]);
    }
    CLEAR(a);
    CLEAR(b);
    CLEAR(len);
    for (int c = 0; c < 3; c++) {
        CLEAR(dv[c]);
        CLEAR(N0[c]);
        CLEAR(P[c]);
        CLEAR(N[c]);
        CLEAR(V[c]);
        for (int k = 0; k < 3; k++) CLEAR(acc[k][c]);
    }
}
