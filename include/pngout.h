/* pngout.h -- pixels in memory to a PNG in memory, with libpng.
 *
 *   struct pngout_image im = {px, w, h, 16, true, true}; // phong_render's output
 *   char *png; size_t len;
 *   if (pngout_encode(&im, NULL, &png, &len) != 0) ... // out of memory: 500
 *   ... mem_free(png);
 *
 * Pixels are rows top to bottom, channels R, G, B (, A), uint8_t or uint16_t
 * in host byte order -- what phong_render() writes. A "srgb" image gets an
 * sRGB chunk (rendering intent perceptual); a linear one no colour-space
 * chunk at all (no gAMA, no cHRM, no iCCP, no sRGB). setjmp/longjmp stays in
 * pngout.c; libpng allocates through alloc.h. A PNG is returned whole or not
 * at all. (Not "png.h": that would shadow libpng's own header.)
 */
#ifndef PHONGD_PNGOUT_H
#define PHONGD_PNGOUT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct pngout_image {
    const void *pixels;
    uint32_t width, height; /* >= 1 */
    unsigned bit_depth;     /* 8 or 16 */
    bool alpha;             /* RGBA, else RGB */
    bool srgb;              /* write an sRGB chunk */
};

/* zlib and filter settings; NULL in pngout_encode() means
 * pngout_default_params(bit_depth). */
struct pngout_params {
    int level;    /* zlib level 0..9 */
    int filters;  /* libpng PNG_FILTER_* mask (PNG_ALL_FILTERS: adaptive) */
    int strategy; /* zlib Z_DEFAULT_STRATEGY, Z_FILTERED, Z_RLE, ... */
};

/* The measured choice for this bit depth (pngout.c has the table): 8 bit
 * NONE at zlib level 4, 16 bit UP at level 1. */
struct pngout_params pngout_default_params(unsigned bit_depth);

/* Encodes im; returns 0 with a mem_alloc'd PNG in *png (*len bytes, caller
 * frees with mem_free), or -1 (out of memory, or a libpng error: bad
 * arguments) with *png = NULL, *len = 0. */
int pngout_encode(const struct pngout_image *im, const struct pngout_params *params, char **png,
                  size_t *len);

#endif
