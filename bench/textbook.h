/* textbook.h -- the naive scalar baseline the benchmark measures the core against.
 *
 * What a first ray tracer from a graphics lecture does: double precision, the
 * quadratic formula with b^2 - 4ac, pow() for every power, one straightforward
 * loop over every pixel of the image (no span culling, no threads, no SIMD),
 * and v * (2^bits - 1) + 0.5 truncated for the output. Same input (a validated
 * struct phong_scene) and the same output layout as phong_render(), so the two
 * can be timed and compared pixel for pixel. Not part of the product.
 */
#ifndef PHONGD_BENCH_TEXTBOOK_H
#define PHONGD_BENCH_TEXTBOOK_H

#include "phong.h"

/* Renders s->image.region into out (phong_image_bytes(s) bytes, phong_render's
 * layout). Never fails. */
void textbook_render(const struct phong_scene *s, void *out);

#endif
