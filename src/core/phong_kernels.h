/* phong_kernels.h -- private to src/core/: the DOUBLE path's two kernels,
 * as the dispatcher (phong.c) calls them. Each renders pixels of one row
 * into the region's row buffer (image columns c0 .. c1 - 1 at row offsets
 * c - region x), in the output o says, and returns the pixels it shaded. Not
 * part of the API. */
#ifndef PHONGD_PHONG_KERNELS_H
#define PHONGD_PHONG_KERNELS_H

#include "core/phong_colour.h"
#include "core/phong_shade.h"

/* phong_scalar.c: the DOUBLE path by phong__trace_double per sample (the
 * definition; the batched kernel gives its bytes). Returns c1 - c0. */
uint64_t phong__render_row_scalar(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row);

/* phong_dbatch.c: true if phong__render_row_dbatch should render this
 * scene's rows (it is the scalar DOUBLE arithmetic, bit for bit, in either
 * output; this gate is about speed) */
bool phong__dbatch_ok(const struct phong__ctx *x);
/* The DOUBLE path's pixels c0..c1-1 of row j, computed in batches: the
 * scalar loop's bytes; returns the pixels shaded */
uint64_t phong__render_row_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                  uint32_t c0, uint32_t c1, void *row);
/* the same bytes for the n pixels of row j at image columns cols[] (any
 * order, each once): the float path's scattered fallback pixels */
uint64_t phong__render_cols_dbatch(const struct phong__ctx *x, const struct phong__out *o, uint32_t j,
                                   const uint32_t *cols, uint32_t n, void *row);

#endif
