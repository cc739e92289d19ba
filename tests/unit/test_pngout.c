/* test_pngout.c -- small asymmetric fixtures through pngout and back through
 * libpng: every sample, the header, the chunk list, 8 and 16 bit, RGB and
 * RGBA, sRGB or nothing; allocation failure at every step. */
#include <isa-l/igzip_lib.h>
#include <png.h>
#include <setjmp.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "output/pngout.h"
#include "util/pool.h"

struct mem {
    const unsigned char *p;
    size_t len, off;
};

static void read_cb(png_structp png, png_bytep out, size_t n)
{
    struct mem *m = png_get_io_ptr(png);
    if (m->off + n > m->len) png_error(png, "truncated");
    memcpy(out, m->p + m->off, n);
    m->off += n;
}

/* Decodes png into samples (as numbers, row major); returns 0 or -1. */
static int decode(const char *data, size_t len, uint32_t *w, uint32_t *h, int *depth, int *ch,
                  unsigned *samples, size_t max)
{
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    struct mem m = {(const unsigned char *)data, len, 0};
    unsigned char *volatile row = NULL;
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, NULL);
        free(row);
        return -1;
    }
    png_set_read_fn(png, &m, read_cb);
    png_read_info(png, info);
    *w = png_get_image_width(png, info);
    *h = png_get_image_height(png, info);
    *depth = png_get_bit_depth(png, info);
    *ch = png_get_channels(png, info);
    size_t stride = png_get_rowbytes(png, info);
    row = malloc(stride);
    size_t k = 0;
    for (uint32_t y = 0; y < *h; y++) {
        png_read_row(png, row, NULL);
        for (size_t i = 0; i < (size_t)*w * (size_t)*ch; i++) {
            unsigned v = *depth == 16 ? ((unsigned)row[2 * i] << 8) | row[2 * i + 1] : row[i];
            if (k < max) samples[k++] = v;
        }
    }
    png_read_end(png, info);
    png_destroy_read_struct(&png, &info, NULL);
    free(row);
    return m.off == len ? 0 : -1; /* nothing after IEND */
}

/* The chunk names in order, space separated, IDAT runs collapsed. */
static void chunks(const char *data, size_t len, char *out, size_t size)
{
    const unsigned char *p = (const unsigned char *)data;
    size_t off = 8;
    out[0] = '\0';
    while (off + 12 <= len) {
        uint32_t n = ((uint32_t)p[off] << 24) | ((uint32_t)p[off + 1] << 16) |
                     ((uint32_t)p[off + 2] << 8) | p[off + 3];
        char name[5];
        memcpy(name, p + off + 4, 4);
        name[4] = '\0';
        size_t ol = strlen(out);
        if (!(ol >= 4 && !strcmp(name, "IDAT") && !strcmp(out + ol - 4, "IDAT")) &&
            ol + 6 < size) {
            if (ol) strcat(out, " ");
            strcat(out, name);
        }
        off += 12 + (size_t)n;
    }
}

/* value of sample (x, y, c) in the fixture: all different, none symmetric */
static unsigned fixture(uint32_t x, uint32_t y, int c, int depth)
{
    unsigned v = (x * 37u + y * 101u + (unsigned)c * 53u + x * y * 7u) % 251u;
    /* (as stored: wide images wrap the 16-bit value) */
    return depth == 16 ? v * 257u + x * 3u + (unsigned)c : v;
}

/* pngout_rows over pixels in memory: what the handler's renderer does, a
 * block of rows at a time, to any stride; counts the rows asked for. */
struct mem_rows {
    const unsigned char *px;
    size_t row_bytes;
    uint32_t fail_at; /* a fill that reaches this row returns 7 (UINT32_MAX: never) */
    _Atomic unsigned long rows;
};

static int mem_rows_fill(void *ctx, uint32_t y, uint32_t n, void *dst, size_t stride)
{
    struct mem_rows *m = ctx;
    for (uint32_t k = 0; k < n; k++) {
        if (y + k == m->fail_at) return 7;
        memcpy((unsigned char *)dst + k * stride, m->px + (size_t)(y + k) * m->row_bytes, m->row_bytes);
    }
    m->rows += n;
    return 0;
}

/* The same image by pngout_encode_rows: the same bytes, every row asked for
 * at least once and at most twice (the row above a later part's first). */
static void same_by_rows(const struct pngout_image *im, const struct pngout_params *pp,
                         const char *png, size_t len)
{
    size_t row_bytes = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bit_depth / 8);
    struct mem_rows m = {im->pixels, row_bytes, UINT32_MAX, 0};
    struct pngout_rows src = {mem_rows_fill, &m};
    struct pngout_image blind = *im;
    blind.pixels = NULL;
    char *png2 = NULL;
    size_t len2 = 0;
    int r = pngout_encode_rows(&blind, &src, pp, &png2, &len2);
    checkf(r == 0 && len2 == len && !memcmp(png, png2, len),
           "%ux%u %u-bit %s: rows made on demand encode to the same %zu bytes (got %zu, rc %d)",
           im->width, im->height, im->bit_depth, im->alpha ? "RGBA" : "RGB", len, len2, r);
    checkf(m.rows >= im->height && m.rows < 2u * im->height + 1,
           "%ux%u: each row asked for once (plus the rows above the parts): %lu for %u rows",
           im->width, im->height, (unsigned long)m.rows, im->height);
    mem_free(png2);
    /* a fill that fails stops the encode with its value, nothing returned */
    m.fail_at = im->height / 2;
    r = pngout_encode_rows(&blind, &src, pp, &png2, &len2);
    checkf(r == 7 && png2 == NULL && len2 == 0,
           "%ux%u: a fill that fails at row %u ends the encode with its value (rc %d)", im->width,
           im->height, m.fail_at, r);
}

static void one_with(uint32_t w, uint32_t h, unsigned depth, bool alpha, bool srgb,
                     const struct pngout_params *pp)
{
    int ch = alpha ? 4 : 3;
    size_t n = (size_t)w * h * (size_t)ch;
    void *px = mem_alloc(n * (depth / 8));
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++)
            for (int c = 0; c < ch; c++) {
                size_t i = ((size_t)y * w + x) * (size_t)ch + (size_t)c;
                if (depth == 16) ((uint16_t *)px)[i] = (uint16_t)fixture(x, y, c, 16);
                else ((uint8_t *)px)[i] = (uint8_t)fixture(x, y, c, 8);
            }
    struct pngout_image im = {px, w, h, depth, alpha, srgb};
    char *png;
    size_t len;
    int r = pngout_encode(&im, pp, &png, &len);
    if (r == 0) same_by_rows(&im, pp, png, len);
    checkf(r == 0 && png && len > 8 && !memcmp(png, "\x89PNG\r\n\x1a\n", 8),
           "%ux%u %u-bit %s%s encodes to a PNG (%s level %d filter %d)", w, h, depth,
           alpha ? "RGBA" : "RGB", srgb ? " sRGB" : "",
           pp ? (pp->engine == PNGOUT_ENGINE_ISAL ? "ISA-L" : "zlib") : "default",
           pp ? pp->level : -1, pp ? pp->filters : -1);
    if (r == 0) {
        unsigned *got = calloc(n, sizeof *got);
        uint32_t gw, gh;
        int gd, gc;
        int d = decode(png, len, &gw, &gh, &gd, &gc, got, n);
        checkf(d == 0 && gw == w && gh == h && gd == (int)depth && gc == ch,
               "%ux%u %u-bit %d channels reads back with the same header", w, h, depth, ch);
        size_t bad = 0;
        for (uint32_t y = 0; y < h && d == 0; y++)
            for (uint32_t x = 0; x < w; x++)
                for (int c = 0; c < ch; c++)
                    if (got[((size_t)y * w + x) * (size_t)ch + (size_t)c] != (fixture(x, y, c, (int)depth) & 0xffffu)) bad++;
        checkf(d == 0 && bad == 0,
               "%ux%u %u-bit %s: every sample reads back at its place (no flip, no swap, "
               "host byte order handled) (%zu wrong)",
               w, h, depth, alpha ? "RGBA" : "RGB", bad);
        char names[256];
        chunks(png, len, names, sizeof names);
        checkf(!strcmp(names, srgb ? "IHDR sRGB IDAT IEND" : "IHDR IDAT IEND"),
               "%s image has chunks \"%s\" (got \"%s\")", srgb ? "an sRGB" : "a linear",
               srgb ? "IHDR sRGB IDAT IEND" : "IHDR IDAT IEND", names);
        free(got);
        mem_free(png);
    }
    mem_free(px);
}

static void one(uint32_t w, uint32_t h, unsigned depth, bool alpha, bool srgb)
{
    one_with(w, h, depth, alpha, srgb, NULL);
}

int main(void)
{
    mem_init_from_env();
    one(6, 5, 8, false, false);
    one(6, 5, 8, true, true);
    one(6, 5, 16, false, true);
    one(6, 5, 16, true, false);
    one(1, 1, 8, false, false);
    one(1, 7, 16, true, true);
    one(7, 1, 8, true, false);
    one(300, 200, 16, false, false);

    /* every filter (rows filtered here, not by libpng) with both deflaters,
     * on images spanning several 256 KiB filter blocks, read back by libpng */
    static const int filt[] = {PNG_FILTER_NONE, PNG_FILTER_SUB, PNG_FILTER_UP, PNG_FILTER_PAETH};
    for (int e = 0; e < 2; e++)
        for (size_t f = 0; f < 4; f++) {
            struct pngout_params pp = {e ? 1 : 4, filt[f], f == 2 ? Z_RLE : Z_DEFAULT_STRATEGY,
                                       e ? PNGOUT_ENGINE_ISAL : PNGOUT_ENGINE_ZLIB, 1, NULL};
            one_with(300, 200, 16, true, false, &pp);
            one_with(257, 400, 8, false, true, &pp);
            one_with(1, 3, 16, false, false, &pp);
        }
    for (int level = 0; level <= 3; level++) {
        struct pngout_params pp = {level, PNG_FILTER_UP, 0, PNGOUT_ENGINE_ISAL, 1, NULL};
        one_with(90, 70, 8, true, false, &pp);
    }
    {
        uint8_t one_px[3] = {1, 2, 3};
        struct pngout_image im1 = {one_px, 1, 1, 8, false, false};
        struct pngout_params bad_level = {4, PNG_FILTER_NONE, 0, PNGOUT_ENGINE_ISAL, 1, NULL};
        char *p1;
        size_t l1;
        check(pngout_encode(&im1, &bad_level, &p1, &l1) == -1 && p1 == NULL && l1 == 0,
              "ISA-L level 4 (past ISAL_DEF_MAX_LEVEL) is refused, nothing returned");
    }

    /* Images of several parts (about 192 KiB of pixels each), deflated on
     * their own and joined under one zlib header: every sample reads back,
     * with every filter; and the bytes are the same with 1, 2 or 5 threads. */
    {
        static const struct { uint32_t w, h; unsigned depth; bool alpha; } multi[] = {
            {600, 500, 8, false},  /* 900 000 bytes: 4 parts */
            {512, 512, 8, true},   /* 1 MiB: 5 parts */
            {1024, 1024, 16, true} /* 8 MiB: 16 parts (the most) */
        };
        for (size_t b = 0; b < sizeof multi / sizeof multi[0]; b++)
            for (size_t f = 0; f < 4; f++) {
                struct pngout_params pp = {1, filt[f], 0, PNGOUT_ENGINE_ISAL, 2, NULL};
                one_with(multi[b].w, multi[b].h, multi[b].depth, multi[b].alpha, false, &pp);
            }
        size_t n = (size_t)1024 * 1024 * 4;
        uint16_t *px = mem_alloc(n * 2);
        for (size_t i = 0; i < n; i++) px[i] = (uint16_t)((i / 4 % 1024 < 512 ? 9000 : 60000) + i % 4);
        struct pngout_image im = {px, 1024, 1024, 16, true, false};
        char *ref = NULL, *got = NULL;
        size_t rlen = 0, glen = 0;
        struct pngout_params pp = pngout_default_params(16);
        int r = pngout_encode(&im, &pp, &ref, &rlen);
        int same = r == 0;
        struct pool *pool = pool_create(4);
        pp.pool = pool;
        for (unsigned t = 2; t <= 5 && same; t += 3) {
            pp.threads = t;
            same = pngout_encode(&im, &pp, &got, &glen) == 0 && glen == rlen && !memcmp(got, ref, rlen);
            mem_free(got);
            got = NULL;
        }
        checkf(same, "a 16-part image: the same %zu bytes with 1, 2 and 5 threads", rlen);
        /* made on demand by the pool's threads at once: the same bytes */
        {
            struct mem_rows m = {(const unsigned char *)px, 1024 * 8, UINT32_MAX, 0};
            struct pngout_rows src = {mem_rows_fill, &m};
            struct pngout_image blind = im;
            blind.pixels = NULL;
            pp.threads = 5;
            int rr = pngout_encode_rows(&blind, &src, &pp, &got, &glen);
            checkf(rr == 0 && glen == rlen && !memcmp(got, ref, rlen),
                   "a 16-part image made on demand on 5 threads: the same %zu bytes", rlen);
            mem_free(got);
            got = NULL;
        }
        /* The deflate stream and its level buffer are not zeroed: encode
         * again after the heap's free blocks of their sizes were filled with
         * garbage (so that the encoder is handed them back), and get the
         * same bytes. */
        {
            static const size_t sizes[] = {sizeof(struct isal_zstream), ISAL_DEF_LVL1_DEFAULT,
                                           256 * 1024, 1u << 20};
            void *junk[sizeof sizes / sizeof sizes[0]];
            for (size_t k = 0; k < sizeof sizes / sizeof sizes[0]; k++) {
                junk[k] = malloc(sizes[k]);
                if (junk[k])
                    for (size_t i = 0; i < sizes[k]; i++) ((unsigned char *)junk[k])[i] = (unsigned char)(i * 131u + 0xa5u);
            }
            for (size_t k = 0; k < sizeof sizes / sizeof sizes[0]; k++) free(junk[k]);
            pp.threads = 1;
            int rr = pngout_encode(&im, &pp, &got, &glen);
            checkf(rr == 0 && glen == rlen && !memcmp(got, ref, rlen),
                   "encoded again over garbage in the freed heap: the same %zu bytes", rlen);
            mem_free(got);
            got = NULL;
        }
        checkf(pool && pool_worker_tasks(pool) > 0,
               "and the parts really went to the pool's workers (%lu parts)", pool_worker_tasks(pool));
        /* out of memory in any part, with two threads: -1 and no PNG */
        int fails = 0, wrongs = 0;
        pp.threads = 2;
        for (long k = 0; k < 80; k++) {
            mem_fail_after(k);
            int rr = pngout_encode(&im, &pp, &got, &glen);
            mem_fail_after(-1);
            if (rr == 0) {
                mem_free(got);
                break;
            }
            fails++;
            if (got || glen) wrongs++;
        }
        checkf(fails > 0 && wrongs == 0,
               "16 parts on 2 threads: each of the first %d allocations failing gives -1, no PNG",
               fails);
        pool_destroy(pool);
        mem_free(ref);
        mem_free(px);
    }

    /* the sRGB chunk says perceptual intent (0) */
    uint8_t px[3] = {1, 2, 3};
    struct pngout_image im = {px, 1, 1, 8, false, true};
    char *png;
    size_t len;
    int enc = pngout_encode(&im, NULL, &png, &len);
    check(enc == 0 && png, "a 1x1 sRGB image encodes");
    {
        const char *s = NULL;
        for (size_t i = 0; enc == 0 && png && i + 5 <= len && !s; i++)
            if (!memcmp(png + i, "sRGB", 4)) s = png + i;
        check(s && s[4] == 0, "the sRGB chunk carries rendering intent 0 (perceptual)");
        if (enc == 0) mem_free(png);
    }
    struct pngout_image bad = {px, 1, 1, 12, false, false};
    check(pngout_encode(&bad, NULL, &png, &len) == -1 && png == NULL && len == 0,
          "a bit depth of 12 is refused, nothing returned");

    struct pngout_params p8 = pngout_default_params(8), p16 = pngout_default_params(16);
    check(p8.engine == PNGOUT_ENGINE_ISAL && p8.level == 1 && p8.filters == PNG_FILTER_NONE,
          "8 bit: filter NONE, ISA-L level 1 (measured)");
    check(p16.engine == PNGOUT_ENGINE_ISAL && p16.level == 1 && p16.filters == PNG_FILTER_UP,
          "16 bit: filter UP, ISA-L level 1 (measured)");

    /* out of memory at every allocation: -1 and nothing leaks (ASan), until it works */
    uint16_t big[64 * 64 * 4];
    for (size_t i = 0; i < sizeof big / sizeof big[0]; i++) big[i] = (uint16_t)(i * 2654435761u);
    struct pngout_image bim = {big, 64, 64, 16, true, true};
    int failures = 0, wrong = 0;
    for (long k = 0; k < 200; k++) {
        mem_fail_after(k);
        int r = pngout_encode(&bim, NULL, &png, &len);
        mem_fail_after(-1);
        if (r == 0) {
            mem_free(png);
            break;
        }
        failures++;
        if (png || len) wrong++;
    }
    checkf(failures > 0 && wrong == 0,
           "each of the first %d allocations failing gives -1 with no PNG, then it succeeds",
           failures);
    return test_report("test_pngout");
}
