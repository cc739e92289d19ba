/* ref_cr.h -- the correctly rounded reference for /v1/intensities.
 *
 * Written from the contract (api/scene-v1.1.md, "What is computed") with
 * MPFI, GNU's interval arithmetic over MPFR, sharing no code with src/ (the
 * service computes with a running error analysis in long double and MPFR;
 * this evaluates the textbook forms in intervals): every value is an
 * interval that provably holds the exact value of the formulas on the
 * scene's doubles, evaluated at 256, 512, ... bits until both ends round to
 * the same double. An exact value (a product of doubles, a sum of those)
 * is a point interval, so an exact midpoint rounds to even.
 *
 *   double v[REF_CR_VALUES];
 *   int m = ref_cr_point(&scene, p, 0, v);      // the exact sides
 *   for (unsigned sides = 1; sides < 1u << m; sides++) ref_cr_point(&scene, p, sides, v);
 *
 * The contract lets a point within 1e-14 of a discontinuity take either
 * side: each such decision met (|ndl| <= 1e-14 for a light with specular,
 * |c - cos(cutoff)| <= 1e-14, |L + V| <= 1e-14 for Blinn-Phong, |O - C| within
 * 1e-14 r of r, and d = 0, E = P where the interval cannot exclude them) is
 * taken by one bit of sides, in the order met (bit 0 first; a set bit takes
 * the lit / inside-the-cone / inside-the-sphere / non-zero side). Not
 * thread-safe.
 */
#ifndef PHONGD_REF_CR_H
#define PHONGD_REF_CR_H

#include "phong.h"

/* v[0..2] rgb (clamped), v[3 + 3 t + c] term t (emission, ambient, diffuse,
 * specular) of channel c */
#define REF_CR_VALUES 15

/* The correctly rounded values at point p (P = C + r norm(p - C)) with the
 * ambiguous decisions taken as sides says. Returns the number of ambiguous
 * decisions met (at most 16 are told apart; more share bit 15), or -1 if
 * some value was still undecided at 16384 bits (v then holds the rounded
 * midpoints of the intervals). */
int ref_cr_point(const struct phong_scene *s, const double p[3], unsigned sides,
                 double v[REF_CR_VALUES]);

/* The bits of the last ref_cr_point's largest precision. */
long ref_cr_last_prec(void);

#endif
