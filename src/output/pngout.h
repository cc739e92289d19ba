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
 * adler32), so that threads can share the work and the bytes stay the same.
 * pngout_encode returns a PNG whole or not at all; pngout_stream hands the
 * same bytes out a piece at a time, holding a part's rows and not the file.
 * (Not "png.h": that would shadow libpng's own header.)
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

/* STREAMED: pngout_encode_rows' bytes a piece at a time, for an answer sent
 * while it is made. The PNG's one IDAT chunk gives its length before its
 * data, so the file cannot start before every part is deflated:
 *
 *   struct pngout_stream *s;
 *   if (pngout_stream_open(&im, &src, &params, keep, &s)) ...  // first pass
 *   size_t total = pngout_stream_length(s);                   // known now
 *   struct body b; body_init(&b, SIZE_MAX - 1);
 *   do { b.len = 0; rc = pngout_stream_next(s, &b, 65536); send(b.data, b.len); }
 *   while (rc == 0 && b.len);
 *   body_free(&b); pngout_stream_close(s);
 *
 * pngout_stream_open deflates every part (on params' pool and threads, as
 * pngout_encode_rows does) and keeps their bytes while they take at most
 * keep bytes in all (SIZE_MAX: always, which is what pngout_encode does);
 * past it none is kept, only each part's length and checksum, and each part
 * is deflated again from src, a block of rows at a time, as
 * pngout_stream_next reaches it: src is read twice, and must give the same
 * rows both times. Returns 0 with *s set, else -1 or fill's value with *s
 * NULL. The stream holds a copy of im, src and params (what they point to
 * must outlive it). */
struct pngout_stream;
struct body; /* util/body.h */
int pngout_stream_open(const struct pngout_image *im, const struct pngout_rows *src,
                       const struct pngout_params *params, size_t keep,
                       struct pngout_stream **s);
/* The file's total bytes. */
size_t pngout_stream_length(const struct pngout_stream *s);
/* Whether the first pass kept every part (nothing is deflated twice). */
bool pngout_stream_kept(const struct pngout_stream *s);
/* The bytes the stream holds now (kept parts, a part's rows and deflate
 * state), for a caller's memory bound. */
size_t pngout_stream_memory(const struct pngout_stream *s);
/* Appends the file's next bytes to out: at least want of them (a kept
 * part's whole bytes, or a block of a part's rows deflated: a few hundred
 * KiB at most past want), or all that is left. 0 with nothing appended:
 * the file is complete. Else -1 (out of memory, a part deflated again to
 * other bytes) or fill's value, and the file cannot be finished. Not on
 * the pool: a part's rows are asked of src on this thread (src may split
 * them over a pool of its own). */
int pngout_stream_next(struct pngout_stream *s, struct body *out, size_t want);
/* Frees the stream, at any point. NULL is a no-op. */
void pngout_stream_close(struct pngout_stream *s);

#endif
