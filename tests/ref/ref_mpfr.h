/* ref_mpfr.h -- the independent high-precision reference for the shading core.
 *
 * Written from the contract (shared/scene-v1.1.md, "What is computed" and
 * "Output") with GNU MPFR, sharing no code with src/: the textbook formulas
 * (the quadratic for the hit, pow() for the powers, the ray from E), each
 * evaluated with at least 200 bits, and more when the scene is badly scaled
 * (2 log2(max coordinate / r) + log2(1 / tan(fov/2)) extra bits, up to 4000),
 * so that the cancellations the textbook forms suffer do not reach the
 * result. Only the struct types of phong.h are used.
 *
 *   double rgb[3], terms[4][3];
 *   ref_shade_point(&scene, p, rgb, terms);     // the contract's value at p
 *   ref_render(&scene, buf);                    // buf: phong_image_bytes(&scene)
 *   if (!ref_pixel_near_silhouette(&scene, i, j)) compare ...
 *
 * Slow (tens of microseconds per sample and light): for test images of a few
 * thousand pixels, not for 1024^2. Not thread-safe (MPFR caches; one caller).
 */
#ifndef PHONGD_REF_MPFR_H
#define PHONGD_REF_MPFR_H

#include <stdint.h>

#include "phong.h"

/* The exact intensities at the surface point P = C + r norm(p - C), rounded
 * to double: rgb clamped to [0, 1], terms (may be NULL) unclamped, in the
 * order emission, ambient, diffuse, specular. */
void ref_shade_point(const struct phong_scene *s, const double p[3], double rgb[3], double terms[4][3]);

/* 1 if the point of the last ref_shade_point is one the contract excepts
 * from the points bound: within 1e-14 of a discontinuity (|ndl| for a light
 * with specular, |c - cos(cutoff)|, Blinn-Phong's |L + V|, O within 1e-14 r
 * of the sphere), or a power 0 < e < 1 of a base below 1e-5. */
int ref_last_exempt(void);

/* The correctly rounded pixels of s->image.region, in exactly phong_render's
 * layout (rows top to bottom, R G B (A), uint8_t or host-order uint16_t). */
void ref_render(const struct phong_scene *s, void *out);

/* ref_render with the image showing one term of the contract in place of I
 * (image.term, 1.1): term 0 is I itself, 1 emission, 2 ambient, 3 diffuse,
 * 4 specular; that term alone, clamped, averaged and quantised as I is.
 * Computed from the term's own sum (the scene's material untouched), not by
 * zeroing coefficients as phongd does. */
void ref_render_term(const struct phong_scene *s, int term, void *out);

/* The EXR reference (image.format "exr", 1.1): the exact unclamped mean of
 * each pixel's samples' I (or of the term, as ref_render_term; a miss counts
 * the background unclamped, or 0 with alpha, where A = hits / k^2 and the
 * colour is premultiplied), rounded once to the channel type: bits 16 to
 * binary16 bit patterns (uint16_t), bits 32 to float; round to nearest
 * even. Layout as ref_render: rows, R G B (A). */
void ref_render_linear(const struct phong_scene *s, int term, unsigned bits, void *out);

/* v >= 0 rounded to binary16 by MPFR (nearest, ties to even), as bits. */
uint16_t ref_half(double v);

/* 1 if some sample ray of pixel (i, j) (full-image coordinates) passes within
 * 1e-6 r of the silhouette (its distance to C within 1e-6 r of r), the
 * pixels the contract lets show either side; else 0. */
int ref_pixel_near_silhouette(const struct phong_scene *s, uint32_t i, uint32_t j);

/* 1 if the pixel is near the silhouette, or some hitting sample lies within
 * tol of another discontinuity of the model: |ndl| <= tol for a light with
 * specular (the specular term switches on at ndl = 0), |c - cos(cutoff)| <=
 * tol for a spot cone, |L + V| <= tol for Blinn-Phong. Such pixels may
 * legitimately round either side of a jump. */
int ref_pixel_ambiguous(const struct phong_scene *s, uint32_t i, uint32_t j, double tol);

/* The exact value of one channel of pixel (i, j) before quantisation, after
 * the sRGB transfer when asked (for error measurements in LSB). */
double ref_pixel_value(const struct phong_scene *s, uint32_t i, uint32_t j, int channel);

#endif
