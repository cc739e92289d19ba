/* pngmeasure -- the measurement behind pngout.c's compression choice.
 *
 *   pngmeasure [reps] [short]
 *   pngmeasure 1 one SCENE SIZE ENGINE FILTER LEVEL STRATEGY   (one encode, for callgrind)
 *   pngmeasure [reps] threads   (pngout.c's parts: 1 against 2 threads, alternated)
 *
 * "short" measures only the candidates that the full table leaves
 * (zlib: filters NONE, SUB, UP at levels 1..4 x strategies default, FILTERED,
 * RLE, HUFFMAN_ONLY; ISA-L: NONE, SUB, UP at levels 0..3), with more
 * repetitions. "one" indexes: SCENE 0..2, ENGINE 0 zlib / 1 ISA-L, FILTER
 * 0..4 (NONE SUB UP PAETH), STRATEGY 0..3 (default FILTERED RLE HUFFMAN_ONLY).
 *
 * Renders sphere scenes (the README's example sphere; an 8-bit sRGB one with
 * 2x2 samples; a 16-bit RGBA one) at 512x512 and 1024x1024 through the real
 * core, then encodes each through pngout_encode with zlib (levels 1..9 x
 * strategies default, FILTERED; RLE and HUFFMAN_ONLY, which ignore the
 * level) and ISA-L (levels 0..3) x filters NONE, SUB, UP, PAETH, printing the
 * median encode time, the size, and the (single, cold) shading time.
 */
#include <png.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <zlib.h>

#include "util/alloc.h"
#include "output/pngout.h"
#include "scene.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* each scene: everything before "image", and the image's members after width and height */
static const char *const scenes[][2] = {
    {"{\"sphere\":{\"center\":[0,0,0],\"radius\":1},\"material\":{\"ambient\":[0.2,0.2,0.2],"
     "\"diffuse\":[0.85,0.85,0.8],\"specular\":[0.6,0.6,0.6],\"shininess\":40},\"lights\":["
     "{\"type\":\"ambient\",\"color\":[0.2,0.2,0.2]},{\"type\":\"point\",\"position\":[3,4,5],"
     "\"attenuation\":[1,0,0],\"diffuse\":[1,1,1],\"specular\":[1,1,1]}],",
     ",\"background\":[0.1,0.1,0.15]"},
    {"{\"sphere\":{\"radius\":1},\"material\":{\"diffuse\":[0.8,0.2,0.2],\"specular\":[0.4,0.4,0.4],"
     "\"shininess\":60},",
     ",\"samples\":2,\"encoding\":\"srgb\""},
    {"{\"sphere\":{\"radius\":1},\"material\":{\"diffuse\":[0.8,0.2,0.2],\"specular\":[0.4,0.4,0.4],"
     "\"shininess\":60},",
     ",\"bit_depth\":16,\"alpha\":true,\"encoding\":\"srgb\""},
};
static const char *const scene_names[] = {"example 8-bit RGB", "sRGB 2x2 samples 8-bit RGB",
                                          "sRGB 16-bit RGBA"};

static const int filters[] = {PNG_FILTER_NONE, PNG_FILTER_SUB, PNG_FILTER_UP, PNG_FILTER_PAETH};
static const char *const fnames[] = {"NONE", "SUB", "UP", "PAETH"};
static const int strategies[] = {Z_DEFAULT_STRATEGY, Z_FILTERED, Z_RLE, Z_HUFFMAN_ONLY};
static const char *const snames[] = {"default", "FILTERED", "RLE", "HUFFMAN"};

static void *render(size_t sc, int size, struct scene *s, struct pngout_image *im, double *shade)
{
    char json[2048];
    snprintf(json, sizeof json, "%s\"image\":{\"width\":%d,\"height\":%d%s}}", scenes[sc][0], size,
             size, scenes[sc][1]);
    struct limits lim = limits_default();
    struct problem pb = {0};
    if (scene_parse(json, strlen(json), SCENE_FOR_RENDER, &lim, s, &pb)) {
        fprintf(stderr, "scene: %s\n", pb.detail);
        exit(1);
    }
    size_t nb = phong_image_bytes(&s->core);
    void *px = mem_alloc(nb);
    double t0 = now();
    phong_render(&s->core, PHONG_PATH_AUTO, px, NULL);
    *shade = now() - t0;
    struct pngout_image i = {px, s->core.image.width, s->core.image.height, s->core.image.bit_depth,
                             s->core.image.alpha, s->core.image.encoding == PHONG_ENCODING_SRGB};
    *im = i;
    return px;
}

int main(int argc, char **argv)
{
    int reps = argc > 1 ? atoi(argv[1]) : 5;
    if (reps < 1) reps = 1;
    bool shortlist = argc > 2 && !strcmp(argv[2], "short");
    if (argc > 8 && !strcmp(argv[2], "one")) {
        struct scene s;
        struct pngout_image im;
        double shade;
        void *px = render((size_t)atoi(argv[3]) % 3, atoi(argv[4]), &s, &im, &shade);
        struct pngout_params pp = {atoi(argv[7]), filters[atoi(argv[6]) & 3],
                                   strategies[atoi(argv[8]) & 3], atoi(argv[5]), 1, NULL};
        char *png;
        size_t len;
        if (pngout_encode(&im, &pp, &png, &len)) return 1;
        printf("%zu bytes\n", len);
        mem_free(png);
        mem_free(px);
        scene_free(&s);
        return 0;
    }
    if (argc > 2 && !strcmp(argv[2], "threads")) {
#ifdef __GLIBC__
        /* the daemon's malloc settings (main.c): freed blocks are reused */
        mallopt(M_MMAP_THRESHOLD, 32 << 20);
        mallopt(M_TRIM_THRESHOLD, 64 << 20);
#endif
        static const int tsizes[] = {512, 1024, 2048};
        for (size_t si = 0; si < 3; si++) {
            struct scene s;
            struct pngout_image im;
            double shade, t[2][64];
            void *px = render(0, tsizes[si], &s, &im, &shade);
            int n = reps < 64 ? reps : 64;
            for (int r = 0; r < n; r++)
                for (int th = 0; th < 2; th++) {
                    struct pngout_params pp = pngout_default_params(8);
                    pp.threads = (unsigned)th + 1;
                    char *png;
                    size_t len;
                    double a = now();
                    if (pngout_encode(&im, &pp, &png, &len)) return 1;
                    t[th][r] = now() - a;
                    mem_free(png);
                }
            qsort(t[0], (size_t)n, sizeof t[0][0], cmp);
            qsort(t[1], (size_t)n, sizeof t[1][0], cmp);
            printf("%s %dx%d: median of %d, 1 thread %.2f ms, 2 threads %.2f ms\n", scene_names[0],
                   tsizes[si], tsizes[si], n, t[0][n / 2] * 1e3, t[1][n / 2] * 1e3);
            mem_free(px);
            scene_free(&s);
        }
        return 0;
    }
    static const int sizes[] = {512, 1024};
    for (size_t sc = 0; sc < sizeof scenes / sizeof scenes[0]; sc++)
        for (size_t si = 0; si < 2; si++) {
            struct scene s;
            struct pngout_image im;
            double shade;
            void *px = render(sc, sizes[si], &s, &im, &shade);
            printf("\n## %s, %dx%d: raw %zu bytes, shading %.2f ms (1 thread)\n", scene_names[sc],
                   sizes[si], sizes[si], phong_image_bytes(&s.core), shade * 1e3);
            printf("%-6s %-8s %-6s %5s %10s %9s\n", "engine", "strategy", "filter", "level", "bytes",
                   "ms");
            for (int eng = 0; eng < 2; eng++)
                for (size_t st = 0; st < 4; st++)
                    for (size_t f = 0; f < 4; f++)
                        for (int level = 0; level <= 9; level++) {
                            if (eng == 1 && (st > 0 || level > 3)) continue;
                            if (eng == 0 && level == 0) continue;
                            if (eng == 0 && st >= 2 && level != 1) continue; /* level-free */
                            if (shortlist && (f > 2 || (eng == 0 && level > 4))) continue;
                            struct pngout_params pp = {level, filters[f], strategies[st], eng, 1, NULL};
                            double t[32];
                            size_t len = 0;
                            int n = reps < 32 ? reps : 32;
                            for (int r = 0; r < n; r++) {
                                char *png;
                                double a = now();
                                if (pngout_encode(&im, &pp, &png, &len)) return 1;
                                t[r] = now() - a;
                                mem_free(png);
                            }
                            qsort(t, (size_t)n, sizeof t[0], cmp);
                            printf("%-6s %-8s %-6s %5d %10zu %9.2f\n", eng ? "isal" : "zlib",
                                   eng ? "-" : snames[st], fnames[f], level, len, t[n / 2] * 1e3);
                        }
            mem_free(px);
            scene_free(&s);
        }
    return 0;
}
