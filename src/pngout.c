/* pngout.c -- libpng into memory (see pngout.h).
 *
 * COMPRESSION CHOICE, by measurement (tests/tools/pngmeasure.c: make
 * $(B)/tools/pngmeasure; median of 15 encodes, 2-core VM, zlib 1.2.13,
 * libpng 1.6.39, all 10 levels x NONE/SUB/UP/PAETH/ALL x default/RLE were
 * measured first; PAETH and ALL (adaptive) were never on the frontier: as
 * small as UP at 2-4x the time). Bytes / milliseconds:
 *
 *                            shading   NONE/1       NONE/4       NONE/5       UP/1         UP/2         RLE UP
 *   example 8-bit 512^2       6.0 ms   55975/3.2    38290/4.2    37027/4.8    47206/3.6    45053/4.0    38985/2.2
 *   example 8-bit 1024^2     23.2 ms  156830/6.5    95249/11.0   85535/11.3  157971/13.8  150289/14.1  135361/12.8
 *   sRGB 4x4 8-bit 512^2     35.0 ms   42117/1.8    28704/3.1    25576/3.2    49732/2.4    47535/3.0    45463/2.2
 *   sRGB 4x4 8-bit 1024^2   156.4 ms  116845/10.3   80368/17.7   66282/20.7  144542/16.4  138008/17.5  119223/11.3
 *   sRGB 16-bit RGBA 512^2   29.8 ms  324008/9.1   311911/27.1  311589/24.9  203474/10.0  198379/11.0  324178/20.5
 *   sRGB 16-bit RGBA 1024^2 215.6 ms 1311790/96.4 1261358/170  1261711/155  664997/61.4  638807/72.8 1127862/65.1
 *   (shading: one thread, the float path; the SUB filter is 10-40 % larger than NONE on 8-bit
 *   and 25-35 % larger than UP on 16-bit, at the same time)
 *
 * 8-bit: filter NONE, level 4. A sphere on a flat background is mostly long
 * runs of one colour, which deflate finds without any filter; level 4 is
 * where zlib switches to lazy matching and files shrink by 30-40 % over
 * levels 1-3, for at most 0.7 of the shading's CPU time. Levels 5-9 gain
 * 3-20 % more for up to 10x the time.
 * 16-bit: filter UP, level 1. The low bytes of smooth 16-bit shading are
 * noise to deflate unless differenced; UP halves the file against NONE at
 * any level and is the fastest of all; higher levels gain 4 % for 20 %+.
 * Both take size x time as the figure of merit, and both stay below the
 * shading's own cost on every image measured.
 */
#include "pngout.h"

#include <png.h>
#include <setjmp.h>
#include <string.h>
#include <zlib.h>

#include "alloc.h"
#include "body.h"

struct pngout_params pngout_default_params(unsigned bit_depth)
{
    struct pngout_params p8 = {4, PNG_FILTER_NONE, Z_DEFAULT_STRATEGY};
    struct pngout_params p16 = {1, PNG_FILTER_UP, Z_DEFAULT_STRATEGY};
    return bit_depth == 16 ? p16 : p8;
}

/* libpng callbacks: memory through alloc.h, output into a struct body. */
static png_voidp png_alloc_cb(png_structp png, png_alloc_size_t size)
{
    (void)png;
    return mem_alloc(size);
}

static void png_free_cb(png_structp png, png_voidp ptr)
{
    (void)png;
    mem_free(ptr);
}

static void png_write_cb(png_structp png, png_bytep data, size_t n)
{
    struct body *out = png_get_io_ptr(png);
    if (body_append(out, data, n) != BODY_OK) png_error(png, "out of memory");
}

static void png_flush_cb(png_structp png) { (void)png; }

/* Errors longjmp back to encode(); warnings are silent (nothing to tell a client). */
static void png_error_cb(png_structp png, png_const_charp msg)
{
    (void)msg;
    png_longjmp(png, 1);
}

static void png_warning_cb(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

static int host_is_little_endian(void)
{
    const uint16_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

/* The libpng part, with everything that lives across setjmp volatile or
 * outside: out is the caller's. Returns 0 or -1. */
static int encode(const struct pngout_image *im, const struct pngout_params *pp, struct body *out)
{
    png_structp png = png_create_write_struct_2(PNG_LIBPNG_VER_STRING, NULL, png_error_cb,
                                                png_warning_cb, NULL, png_alloc_cb, png_free_cb);
    if (!png) return -1;
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, NULL);
        return -1;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return -1;
    }
    png_set_write_fn(png, out, png_write_cb, png_flush_cb);
    png_set_IHDR(png, info, im->width, im->height, (int)im->bit_depth,
                 im->alpha ? PNG_COLOR_TYPE_RGB_ALPHA : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (im->srgb) png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_set_compression_level(png, pp->level);
    png_set_compression_strategy(png, pp->strategy);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, pp->filters);
    png_write_info(png, info);
    if (im->bit_depth == 16 && host_is_little_endian()) png_set_swap(png);
    size_t stride = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bit_depth / 8);
    const unsigned char *row = im->pixels;
    for (uint32_t y = 0; y < im->height; y++, row += stride)
        png_write_row(png, (png_const_bytep)row);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    return 0;
}

int pngout_encode(const struct pngout_image *im, const struct pngout_params *params, char **png,
                  size_t *len)
{
    *png = NULL;
    *len = 0;
    if (!im || !im->pixels || im->width == 0 || im->height == 0 ||
        (im->bit_depth != 8 && im->bit_depth != 16))
        return -1;
    struct pngout_params pp = params ? *params : pngout_default_params(im->bit_depth);
    struct body out;
    body_init(&out, SIZE_MAX - 1);
    /* a first guess at the size saves most regrowth: a sphere on a flat
     * background compresses to a few percent of the raw bytes */
    size_t raw = (size_t)im->width * im->height * (im->alpha ? 4 : 3) * (im->bit_depth / 8);
    if (!body_reserve(&out, raw / 8 + 1024, NULL)) return -1;
    if (encode(im, &pp, &out) != 0) {
        body_free(&out);
        return -1;
    }
    *png = body_take(&out, len);
    return 0;
}
