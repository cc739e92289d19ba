/* textbook.c -- the naive scalar baseline (see textbook.h).
 *
 * Deliberately the version a lecture's exercise would write: every formula of
 * the contract evaluated as written, in double, with pow(), the b^2 - 4ac
 * discriminant, and a loop over every pixel and every light. No attempt at the
 * stable forms: the far-tiny-sphere scene shows what that costs.
 */
#include "textbook.h"

#include <math.h>
#include <stdint.h>

typedef struct {
    double x, y, z;
} vec;

static vec v3(const double a[3])
{
    vec r = {a[0], a[1], a[2]};
    return r;
}
static vec add(vec a, vec b)
{
    vec r = {a.x + b.x, a.y + b.y, a.z + b.z};
    return r;
}
static vec sub(vec a, vec b)
{
    vec r = {a.x - b.x, a.y - b.y, a.z - b.z};
    return r;
}
static vec scale(vec a, double k)
{
    vec r = {a.x * k, a.y * k, a.z * k};
    return r;
}
static double dot(vec a, vec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static double len(vec a) { return sqrt(dot(a, a)); }
static vec normalize(vec a) { return scale(a, 1.0 / len(a)); }
static vec cross(vec a, vec b)
{
    vec r = {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
    return r;
}
static double clamp01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

/* I at hit point P with normal N, viewer direction V: the contract's sum. */
static void shade(const struct phong_scene *s, vec P, vec N, vec V, double out[3])
{
    const struct phong_material *m = &s->material;
    for (int c = 0; c < 3; c++) out[c] = m->emission[c];
    for (size_t k = 0; k < s->nlights; k++) {
        const struct phong_light *l = &s->lights[k];
        if (l->type == PHONG_LIGHT_AMBIENT) {
            for (int c = 0; c < 3; c++) out[c] += m->ambient[c] * l->color[c];
            continue;
        }
        vec L;
        double att = 1.0, spot = 1.0;
        if (l->type == PHONG_LIGHT_DIRECTIONAL) {
            L = normalize(scale(v3(l->direction), -1.0));
        } else {
            vec d = sub(v3(l->position), P);
            double dist = len(d);
            if (dist == 0.0) continue;
            L = scale(d, 1.0 / dist);
            att = 1.0 / (l->attenuation[0] + l->attenuation[1] * dist +
                         l->attenuation[2] * dist * dist);
            if (l->type == PHONG_LIGHT_SPOT && l->cutoff != 180.0) {
                double cs = -dot(L, normalize(v3(l->direction)));
                if (cs < cos(l->cutoff * M_PI / 180.0)) spot = 0.0;
                else spot = pow(cs, l->exponent);
            }
        }
        double ndl = dot(N, L);
        double diff = ndl > 0.0 ? ndl : 0.0;
        double spec = 0.0;
        if (ndl > 0.0) {
            double sv;
            if (s->specular_model == PHONG_MODEL_PHONG) {
                vec R = sub(scale(N, 2.0 * ndl), L);
                sv = dot(R, V);
            } else {
                vec H = add(L, V);
                double hl = len(H);
                sv = hl > 0.0 ? dot(N, scale(H, 1.0 / hl)) : 0.0;
            }
            if (sv < 0.0) sv = 0.0;
            spec = pow(sv, m->shininess);
        }
        for (int c = 0; c < 3; c++)
            out[c] += att * spot *
                      (m->ambient[c] * l->ambient[c] + m->diffuse[c] * l->diffuse[c] * diff +
                       m->specular[c] * l->specular[c] * spec);
    }
}

static double srgb(double v)
{
    return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}

void textbook_render(const struct phong_scene *s, void *out)
{
    const struct phong_camera *cam = &s->camera;
    const struct phong_image *im = &s->image;
    vec E = v3(cam->eye), C = v3(s->center);
    vec w = normalize(sub(v3(cam->look_at), E));
    vec u = normalize(cross(w, v3(cam->up)));
    vec v = cross(u, w);
    double a = (double)im->width / (double)im->height;
    double t = tan(cam->fov * M_PI / 360.0);
    double h = cam->view_height / 2.0;
    bool persp = cam->projection == PHONG_PERSPECTIVE;
    unsigned k = im->samples, nch = im->alpha ? 4 : 3;
    double maxv = im->bit_depth == 16 ? 65535.0 : 255.0;
    double bg[3];
    for (int c = 0; c < 3; c++) bg[c] = clamp01(im->background[c]);
    uint8_t *o8 = out;
    uint16_t *o16 = out;
    size_t idx = 0;
    for (uint32_t j = im->region[1]; j < im->region[1] + im->region[3]; j++) {
        for (uint32_t i = im->region[0]; i < im->region[0] + im->region[2]; i++) {
            double sum[3] = {0, 0, 0}, hitsum[3] = {0, 0, 0};
            unsigned hits = 0;
            for (unsigned q = 0; q < k; q++) {
                for (unsigned p = 0; p < k; p++) {
                    double sx = (p + 0.5) / k, sy = (q + 0.5) / k;
                    double x = 2.0 * (i + sx) / im->width - 1.0;
                    double y = 1.0 - 2.0 * (j + sy) / im->height;
                    vec O, D;
                    if (persp) {
                        O = E;
                        D = normalize(add(w, add(scale(u, x * a * t), scale(v, y * t))));
                    } else {
                        O = add(E, add(scale(u, x * a * h), scale(v, y * h)));
                        D = w;
                    }
                    /* the textbook quadratic: a t^2 + b t + c = 0 */
                    vec oc = sub(O, C);
                    double qa = dot(D, D), qb = 2.0 * dot(oc, D);
                    double qc = dot(oc, oc) - s->radius * s->radius;
                    double disc = qb * qb - 4.0 * qa * qc;
                    double th = -1.0;
                    if (disc >= 0.0) {
                        double sq = sqrt(disc);
                        double t0 = (-qb - sq) / (2.0 * qa), t1 = (-qb + sq) / (2.0 * qa);
                        th = t0 > 0.0 ? t0 : t1;
                    }
                    double I[3];
                    if (th > 0.0) {
                        vec P = add(O, scale(D, th));
                        vec N = normalize(sub(P, C));
                        if (len(oc) < s->radius) N = scale(N, -1.0);
                        vec V = (persp && s->local_viewer) ? normalize(sub(E, P)) : scale(w, -1.0);
                        shade(s, P, N, V, I);
                        for (int c = 0; c < 3; c++) {
                            I[c] = clamp01(I[c]);
                            hitsum[c] += I[c];
                        }
                        hits++;
                    } else {
                        for (int c = 0; c < 3; c++) I[c] = bg[c];
                    }
                    for (int c = 0; c < 3; c++) sum[c] += I[c];
                }
            }
            double px[4];
            unsigned n = k * k;
            for (int c = 0; c < 3; c++) {
                if (im->alpha) px[c] = hits ? hitsum[c] / hits : bg[c];
                else px[c] = sum[c] / n;
                if (im->encoding == PHONG_ENCODING_SRGB) px[c] = srgb(px[c]);
            }
            px[3] = (double)hits / n;
            for (unsigned c = 0; c < nch; c++) {
                uint32_t qv = (uint32_t)(px[c] * maxv + 0.5);
                if (im->bit_depth == 16) o16[idx++] = (uint16_t)qv;
                else o8[idx++] = (uint8_t)qv;
            }
        }
    }
}
