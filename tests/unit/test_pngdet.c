/* test_pngdet.c -- the same pixels give the same PNG bytes wherever the
 * encoder's memory happens to be.
 *
 * pngout's ISA-L stream used to deflate the same rows to other (valid) bytes
 * depending on the heap address of its isal_zstream (see squeeze_isal() in
 * src/pngout.c): in the daemon that address depends on what was allocated
 * before, so a repeated request could come back as other bytes. This test
 * supplies the allocator (alloc.h) itself instead of linking src/alloc.o:
 * the isal_zstream is placed in each 64 KiB window of a large mapping in
 * turn (the address bits that mattered are those above the 16th), and every
 * other block mem_alloc() hands out is filled with fresh garbage, as a warm
 * heap's reused blocks are. Every encode must equal the first, bit for bit.
 */
#include <isa-l/igzip_lib.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "output/pngout.h"

/* ---- the allocator under the encoder ---- */

#define WINDOW (64u * 1024)
#define WINDOWS 1024u

static unsigned char *arena;  /* WINDOWS windows and room for one stream */
static size_t arena_len;
static long place = -1;       /* window for the next isal_zstream; -1: malloc */
static uint64_t garbage = 1;  /* xorshift state for filling mem_alloc blocks */

static uint64_t next_garbage(void)
{
    garbage ^= garbage << 13;
    garbage ^= garbage >> 7;
    garbage ^= garbage << 17;
    return garbage;
}

static int in_arena(const void *p)
{
    return arena && (const unsigned char *)p >= arena &&
           (const unsigned char *)p < arena + arena_len;
}

void *mem_alloc(size_t size)
{
    unsigned char *p = malloc(size ? size : 1);
    if (p) /* stale bytes, different on every call */
        for (size_t i = 0; i < size; i += 8) {
            uint64_t g = next_garbage();
            memcpy(p + i, &g, size - i < 8 ? size - i : 8);
        }
    return p;
}

void *mem_calloc(size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size) return NULL;
    if (place >= 0 && count * size == sizeof(struct isal_zstream)) {
        unsigned char *p = arena + (size_t)place * WINDOW + 64;
        memset(p, 0, sizeof(struct isal_zstream));
        return p;
    }
    return calloc(count ? count : 1, size ? size : 1);
}

void *mem_realloc(void *ptr, size_t size) { return realloc(ptr, size ? size : 1); }

void mem_free(void *ptr)
{
    if (!in_arena(ptr)) free(ptr);
}

void mem_fail_after(long n) { (void)n; }
void mem_init_from_env(void) {}

/* ---- images ---- */

struct img {
    uint32_t w, h;
    unsigned depth;
    bool alpha;
    unsigned char *px;
};

static uint64_t rng = 88172645463325252ull;
static uint64_t rnd(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

/* Flat areas of a few levels with some noise: what renders look like, and
 * what gives the match finder choices. */
static void fill_scene(struct img *im)
{
    size_t bpp = (size_t)(im->alpha ? 4 : 3) * (im->depth / 8);
    size_t n = (size_t)im->w * im->h * bpp;
    im->px = malloc(n);
    unsigned levels = 1 + (unsigned)(rnd() % 4);
    unsigned char v[4];
    for (int i = 0; i < 4; i++) v[i] = (unsigned char)rnd();
    for (size_t i = 0; i < n; i++) {
        size_t p = i / bpp;
        uint32_t x = (uint32_t)(p % im->w), y = (uint32_t)(p / im->w);
        im->px[i] = v[(x * 7 / im->w + y * 5 / im->h + (rnd() % 16 == 0)) % levels];
    }
}

static int encode(const struct img *im, char **png, size_t *len)
{
    struct pngout_image pi = {im->px, im->w, im->h, im->depth, im->alpha, false};
    struct pngout_params pp = pngout_default_params(im->depth);
    pp.threads = 1; /* one stream at a time: the arena holds one */
    return pngout_encode(&pi, &pp, png, len);
}

/* Encodes im with the stream in every window; returns how many differ from
 * the encode with the stream on the ordinary heap. */
static unsigned differing_windows(const struct img *im, unsigned step)
{
    char *ref, *png;
    size_t rlen, len;
    place = -1;
    if (encode(im, &ref, &rlen) != 0) return WINDOWS;
    unsigned bad = 0;
    for (unsigned k = 0; k < WINDOWS; k += step) {
        place = k;
        if (encode(im, &png, &len) != 0) {
            bad++;
            continue;
        }
        if (len != rlen || memcmp(png, ref, len) != 0) bad++;
        free(png);
    }
    place = -1;
    free(ref);
    return bad;
}

int main(void)
{
    arena_len = (size_t)WINDOWS * WINDOW + sizeof(struct isal_zstream) + WINDOW;
    arena = mmap(NULL, arena_len, PROT_READ | PROT_WRITE,
                 MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (arena == MAP_FAILED) {
        printf("FAIL - cannot map the test arena\n");
        return test_report("test_pngdet");
    }

    /* The image from issue 12: 3x2, 8-bit RGB, a grey pixel between black
     * ones on both rows (seen as 75 and as 77 bytes from one daemon). */
    static unsigned char issue12[18] = {0, 0, 0, 0x60, 0x60, 0x60, 0, 0, 0,
                                        0, 0, 0, 0x60, 0x60, 0x60, 0, 0, 0};
    struct img first = {3, 2, 8, false, issue12};
    unsigned bad = differing_windows(&first, 1);
    checkf(bad == 0, "issue 12's 3x2 image: same bytes with the stream in each of %u windows "
                     "(%u differ)", WINDOWS, bad);

    /* small scenes of every kind: the shrunken hash table of a small input
     * is where the stream's address showed most */
    for (int i = 0; i < 40; i++) {
        struct img im = {1 + (uint32_t)(rnd() % 12), 1 + (uint32_t)(rnd() % 12),
                         rnd() % 4 == 0 ? 16u : 8u, rnd() % 2 == 0, NULL};
        fill_scene(&im);
        bad = differing_windows(&im, 8);
        checkf(bad == 0, "%ux%u %u-bit %s: same bytes in every 8th of %u windows (%u differ)",
               im.w, im.h, im.depth, im.alpha ? "RGBA" : "RGB", WINDOWS, bad);
        free(im.px);
    }
    /* larger ones: several parts, each its own stream */
    const uint32_t sizes[][2] = {{64, 48}, {300, 200}, {512, 512}};
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        struct img im = {sizes[i][0], sizes[i][1], i == 1 ? 16u : 8u, i == 2, NULL};
        fill_scene(&im);
        unsigned step = im.w * im.h > 100000 ? 64 : 16;
        bad = differing_windows(&im, step);
        checkf(bad == 0, "%ux%u %u-bit %s: same bytes in one in %u of %u windows (%u differ)",
               im.w, im.h, im.depth, im.alpha ? "RGBA" : "RGB", step, WINDOWS, bad);
        free(im.px);
    }
    munmap(arena, arena_len);
    return test_report("test_pngdet");
}
