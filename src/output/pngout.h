/* pngout.h -- pixels in memory to a PNG in memory (ISA-L or zlib deflate).
 *
 *   struct pngout_image im = {px, w, h, 16, true, true}; // phong_render's output
 *   char *png; size_t len;
 *   if (pngout_encode(&im, NULL, &png, &len) != 0) ... // out of memory: 500
 *   ... mem_free(png);
 *
 * Pixels are rows top to bottom, channels R, G, B (, A), uint8_t or uint16_t
 * in host byte order -- what phong_render() writes. A "srgb" image gets an
 * sRGB chunk (rendering intent perceptual); a linear one no colour-space
 * chunk at all (no gAMA, no cHRM, no iCCP, no sRGB). The container (signature,
 * IHDR, sRGB, one IDAT, IEND) is written here; the rows are filtered here and
 * deflated by ISA-L's igzip or zlib, both allocating through alloc.h. With
 * ISA-L the rows are cut into parts by the image's size alone, each deflated
 * on its own (raw deflate, byte-aligned, joined under one zlib header and
 * adler32), so that threads can share the work and the bytes stay the same. A PNG is returned whole or not at all. (Not "png.h": that would
 * shadow libpng's own header.)
 */
#ifndef PHONGD_PNGOUT_H
#define PHONGD_PNGOUT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct pool; /* util/pool.h */

struct pngout_image {
    const void *pixels;
    uint32_t width, height; /* >= 1 */
    unsigned bit_depth;     /* 8 or 16 */
    bool alpha;             /* RGBA, else RGB */
    bool srgb;              /* write an sRGB chunk */
};

enum pngout_engine {
    PNGOUT_ENGINE_ZLIB, /* zlib deflate: level 0..9, strategy */
    PNGOUT_ENGINE_ISAL  /* ISA-L isal_deflate: level 0..3, strategy ignored */
};

/* Deflate and filter settings; NULL in pngout_encode() means
 * pngout_default_params(bit_depth). */
struct pngout_params {
    int level;    /* zlib 0..9, ISA-L 0..3 */
    int filters;  /* one libpng PNG_FILTER_* bit (NONE, SUB, UP, PAETH) applied to
                     every row; of a mask with several, the first in that order */
    int strategy; /* zlib Z_DEFAULT_STRATEGY, Z_FILTERED, Z_RLE, ... */
    int engine;   /* enum pngout_engine */
    unsigned threads; /* ISA-L: the image's parts (~384 KiB of pixels each) are
                         deflated by up to this many threads, the caller's and
                         pool's; 0 or 1 = the caller's only. The bytes do not
                         depend on it. */
    struct pool *pool; /* the workers (util/pool.h); NULL = the caller's only */
};

/* The measured choice for this bit depth (pngout.c has the table): ISA-L
 * level 1, filter NONE for 8 bit, UP for 16 bit; one thread. */
struct pngout_params pngout_default_params(unsigned bit_depth);

/* Encodes im; returns 0 with a mem_alloc'd PNG in *png (*len bytes, caller
 * frees with mem_free), or -1 (out of memory, or a libpng error: bad
 * arguments) with *png = NULL, *len = 0. */
int pngout_encode(const struct pngout_image *im, const struct pngout_params *params, char **png,
                  size_t *len);

#endif
