/* exr.h -- linear pixels in memory to an OpenEXR file in memory (image.format
 * "exr", contract 1.1), written by OpenEXRCore (Debian's libopenexr-dev 3.1),
 * not by hand.
 *
 *   struct exrout_image im = {w, h, x0, y0, W, H, 16, alpha, threads, pool};
 *   char *exr; size_t len;
 *   // from pixels in memory (half bit patterns or floats, rows packed):
 *   if (exrout_encode(&im, px, &exr, &len) != EXROUT_OK) ...     // 500
 *   // or from a row source, never holding the image's pixels:
 *   struct exrout_rows src = {fill, ctx};   // fill packs with exrout_pack
 *   int rc = exrout_encode_rows(&im, &src, &exr, &len);
 *   ... mem_free(exr);
 *
 * The file: one scanline part, channels R, G, B (and A with alpha; stored in
 * OpenEXR's alphabetical order A, B, G, R) of type HALF (bits 16) or FLOAT
 * (bits 32), ZIP compression (16 scanlines a chunk, lossless: OpenEXR's
 * predictor, then ISA-L's level 1 deflate; a chunk it would not shrink is
 * stored), line order increasing y; the data window is the rendered region (x0, y0) ..
 * (x0 + w - 1, y0 + h - 1) and the display window the full image, so tiles
 * of one render are the same image's pieces to any EXR tool; no other
 * attribute (no chromaticities: the values are the scene's linear colours,
 * read as OpenEXR's default Rec. 709 primaries). The same pixels give the
 * same bytes, however many threads compress the chunks (each chunk is
 * compressed on its own and all are written in order). Allocation goes through alloc.h. (Not "openexr.h": that is the
 * library's own header.)
 */
#ifndef PHONGD_EXROUT_H
#define PHONGD_EXROUT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct pool; /* util/pool.h */

/* Which bytes these pixels encode to: raised whenever a change here (the
 * chunks' deflate, the header) makes the same pixels give other bytes, so
 * that a strong ETag computed by an older build is never given to them (the
 * service hashes it into an EXR's tag). "2": the chunks deflated by ISA-L,
 * not zlib. */
#define EXROUT_REVISION "2"

struct exrout_image {
    uint32_t width, height;           /* the data window's size, >= 1 */
    uint32_t x0, y0;                  /* its top-left pixel in the full image */
    uint32_t full_width, full_height; /* the display window (the whole image) */
    unsigned bits;                    /* 16 (half) or 32 (float) */
    bool alpha;                       /* RGBA (premultiplied, as OpenEXR defines it), else RGB */
    unsigned threads;                 /* chunks made and compressed by up to this many threads
                                         of pool at once, the caller's included (0 or 1: the
                                         caller's only); the bytes do not depend on it */
    struct pool *pool;                /* util/pool.h; NULL: the caller's thread only */
};

/* What exrout_encode and exrout_encode_rows answer (a row source's own
 * non-zero values are passed back as they are: keep them positive). */
enum exrout_result {
    EXROUT_OK = 0,
    EXROUT_NO_MEMORY = -1, /* out of memory, or OpenEXRCore refused the arguments */
    EXROUT_NO_LIBRARY = -2 /* OpenEXRCore could not be loaded */
};

/* Where exrout_encode_rows gets the pixels: fill(ctx, y, n, dst, stride,
 * scratch) writes rows y .. y + n - 1 of the data window (channels R, G, B
 * (, A) interleaved, uint16_t half bit patterns for bits 16 or floats for
 * 32, as exrout_pack writes them), row y + k at dst + k * stride, and
 * returns 0, or a positive value to stop the encode (exrout_encode_rows then
 * returns it). It is called from the pool's threads at once, for different
 * rows, one chunk (16 rows, the last one fewer) at a time. scratch is
 * scratch_bytes x n of the caller's (16-byte aligned; NULL when
 * scratch_bytes is 0), kept by each lane from chunk to chunk: room for the
 * source's own rows before they are packed (the core's doubles), without an
 * allocation per chunk. */
struct exrout_rows {
    int (*fill)(void *ctx, uint32_t y, uint32_t n, void *dst, size_t stride, void *scratch);
    void *ctx;
    size_t scratch_bytes; /* per row */
};

/* Whether OpenEXRCore could be loaded (it is loaded on the first call of
 * this or exrout_encode, once per process). */
bool exrout_available(void);

/* Encodes im from pixels (rows top to bottom, packed, as struct
 * exrout_rows's fill writes them): EXROUT_OK with a mem_alloc'd file in *exr
 * (*len bytes, caller frees with mem_free), else EXROUT_NO_MEMORY or
 * EXROUT_NO_LIBRARY with *exr = NULL, *len = 0. */
int exrout_encode(const struct exrout_image *im, const void *pixels, char **exr, size_t *len);

/* The same file from a row source: no image-sized buffer, each chunk's rows
 * made where it is compressed. The same bytes as exrout_encode of the same
 * pixels, however many threads. Returns as exrout_encode does, or the first
 * non-zero value fill returned. */
int exrout_encode_rows(const struct exrout_image *im, const struct exrout_rows *src, char **exr,
                       size_t *len);

/* STREAMED: exrout_encode_rows' bytes a piece at a time, for an answer
 * sent while it is made. The offset table (every chunk's offset, so every
 * compressed chunk's size) comes before the chunks, so the file cannot
 * start before every chunk is compressed:
 *
 *   struct exrout_stream *s;
 *   if (exrout_stream_open(&im, &src, keep, &s) != EXROUT_OK) ...  // first pass
 *   size_t total = exrout_stream_length(s);                       // known now
 *   struct body b; body_init(&b, SIZE_MAX - 1);
 *   do { b.len = 0; rc = exrout_stream_next(s, &b, 65536); send(b.data, b.len); }
 *   while (rc == 0 && b.len);
 *   body_free(&b); exrout_stream_close(s);
 *
 * exrout_stream_open compresses every chunk (on im's pool and threads, as
 * exrout_encode_rows does) and keeps their bytes while they take at most
 * keep in all (SIZE_MAX: always; then the stream holds the whole file);
 * past it none is kept, only each chunk's length, and each chunk is made
 * and compressed again from src when exrout_stream_next reaches it, on the
 * calling thread: src is read twice and must give the same rows both
 * times. Returns EXROUT_OK with *s set, else as exrout_encode_rows with *s
 * NULL. The stream holds copies of im and src (what they point to must
 * outlive it). */
struct exrout_stream;
struct body; /* util/body.h */
int exrout_stream_open(const struct exrout_image *im, const struct exrout_rows *src, size_t keep,
                       struct exrout_stream **s);
/* The file's total bytes. */
size_t exrout_stream_length(const struct exrout_stream *s);
/* Whether the first pass kept every chunk (nothing is compressed twice). */
bool exrout_stream_kept(const struct exrout_stream *s);
/* The bytes the stream holds now (the header and offset table until they
 * are out, a chunk's buffers), for a caller's memory bound. */
size_t exrout_stream_memory(const struct exrout_stream *s);
/* Appends the file's next bytes to out: at least want of them (the header
 * and table, or whole chunks: one chunk at most past want), or all that is
 * left. EXROUT_OK with nothing appended: the file is complete. Else a
 * fill's value or EXROUT_NO_MEMORY (out of memory, or a chunk compressed
 * again to another size), and the file cannot be finished. */
int exrout_stream_next(struct exrout_stream *s, struct body *out, size_t want);
/* Frees the stream, at any point. NULL is a no-op. */
void exrout_stream_close(struct exrout_stream *s);

/* The IEEE 754 binary16 bit pattern nearest v (round to nearest, ties to
 * even), from the double directly (no detour through float, which could
 * round twice): 65520 and above is +inf, below 2^-14 subnormal. For v >= 0
 * or -0; a NaN gives the quiet NaN 0x7e00. */
uint16_t exrout_half(double v);

/* Rounds n doubles once each to the channel type: bits 16 to half bit
 * patterns (exrout_half) in dst as uint16_t, bits 32 to float (the C
 * conversion: round to nearest even) in dst as float. */
void exrout_pack(const double *v, size_t n, unsigned bits, void *dst);

#endif
