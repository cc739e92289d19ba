/* exr.h -- linear pixels in memory to an OpenEXR file in memory (image.format
 * "exr", contract 1.1), written by OpenEXRCore (Debian's libopenexr-dev 3.1),
 * not by hand.
 *
 *   double band[rows * w * ch];                    // phong_render_linear's output
 *   uint16_t *px = mem_alloc(w * h * ch * 2);      // half: bits 16
 *   exrout_pack(band, rows * w * ch, 16, px + ...); // once per band of rows
 *   struct exrout_image im = {px, w, h, x0, y0, W, H, 16, alpha, threads};
 *   char *exr; size_t len;
 *   if (exrout_encode(&im, &exr, &len) != 0) ...   // out of memory: 500
 *   ... mem_free(exr);
 *
 * The file: one scanline part, channels R, G, B (and A with alpha; stored in
 * OpenEXR's alphabetical order A, B, G, R) of type HALF (bits 16) or FLOAT
 * (bits 32), ZIP compression (zlib level 1, 16 scanlines a chunk: lossless), line
 * order increasing y; the data window is the rendered region (x0, y0) ..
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

struct exrout_image {
    const void *pixels;               /* rows top to bottom, channels R, G, B (, A) interleaved:
                                         uint16_t half bit patterns (bits 16) or float (32) */
    uint32_t width, height;           /* the data window's size, >= 1 */
    uint32_t x0, y0;                  /* its top-left pixel in the full image */
    uint32_t full_width, full_height; /* the display window (the whole image) */
    unsigned bits;                    /* 16 (half) or 32 (float) */
    bool alpha;                       /* RGBA (premultiplied, as OpenEXR defines it), else RGB */
    unsigned threads;                 /* chunks compressed by up to this many threads (0 or 1:
                                         the caller's only); the bytes do not depend on it */
};

/* Whether OpenEXRCore could be loaded (it is loaded on the first call of
 * this or exrout_encode, once per process). */
bool exrout_available(void);

/* Encodes im; returns 0 with a mem_alloc'd file in *exr (*len bytes, caller
 * frees with mem_free), -1 (out of memory, or OpenEXRCore refused the
 * arguments) or -2 (OpenEXRCore could not be loaded) with *exr = NULL,
 * *len = 0. */
int exrout_encode(const struct exrout_image *im, char **exr, size_t *len);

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
