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

/* Which bytes these pixels deflate to: raised whenever a change here (the
 * parts, the deflate settings) makes the same pixels encode to other bytes,
 * so that a strong ETag computed by an older build is never given to them
 * (the service hashes it in). */
#define PNGOUT_REVISION "2"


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
    unsigned threads; /* ISA-L: the image's parts (~192 KiB of pixels each) are
                         deflated by up to this many threads, the caller's and
                         pool's; 0 or 1 = the caller's only. The bytes do not
                         depend on it. */
    struct pool *pool; /* the workers (util/pool.h); NULL = the caller's only */
};

/* The chosen parameters for this bit depth (pngout.c says why): ISA-L
 * level 1, filter NONE for 8 bit, UP for 16 bit; one thread. */
struct pngout_params pngout_default_params(unsigned bit_depth);

/* Encodes im; returns 0 with a mem_alloc'd PNG in *png (*len bytes, caller
 * frees with mem_free), or -1 (out of memory, or a deflate error: bad
 * arguments) with *png = NULL, *len = 0. */
int pngout_encode(const struct pngout_image *im, const struct pngout_params *params, char **png,
                  size_t *len);

/* How many parts the image is cut into (a function of the image alone):
 * at most this many threads share one encode. */
unsigned pngout_parts(const struct pngout_image *im, const struct pngout_params *params);

/* Where pngout_encode_rows() gets the rows: fill(ctx, y, n, dst, stride)
 * writes the image's rows y .. y + n - 1 (pixels as above), row y + k at
 * dst + k * stride, leaving the bytes between rows alone, and returns 0, or
 * non-zero to stop the encode (pngout_encode_rows then returns that value).
 * It is called from the pool's threads at once, for different rows. */
struct pngout_rows {
    int (*fill)(void *ctx, uint32_t y, uint32_t n, void *dst, size_t stride);
    void *ctx;
};

/* pngout_encode() of an image that is never whole in memory: each part asks
 * src for its rows a block at a time (im->pixels is not read), so that rows
 * are made, filtered and deflated while they are still in the cache, and no
 * image-sized buffer is allocated. The same bytes as pngout_encode() of the
 * same pixels. Returns 0, -1 (out of memory, bad arguments), or the first
 * non-zero value fill returned. */
int pngout_encode_rows(const struct pngout_image *im, const struct pngout_rows *src,
                       const struct pngout_params *params, char **png, size_t *len);

#endif
