/* pngmeasure -- the measurement behind pngout.c's compression choice.
 *
 *   pngmeasure [reps] [short]
 *
 * "short" measures only the candidates that the full table leaves
 * (filters NONE, SUB, UP at levels 1..6, and RLE), with more repetitions.
 *
 * Renders sphere scenes (the README's example sphere; an 8-bit sRGB one with
 * 4x4 samples; a 16-bit RGBA one) at 512x512 and 1024x1024 through the real
 * core, then encodes each with zlib levels 0..9 x filters NONE, SUB, UP,
 * PAETH, ALL (adaptive) and strategies default and RLE, printing the median
 * encode time, the size, and the shading time for comparison.
 */
#include <png.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <zlib.h>

#include "alloc.h"
#include "pngout.h"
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
     ",\"samples\":4,\"encoding\":\"srgb\""},
    {"{\"sphere\":{\"radius\":1},\"material\":{\"diffuse\":[0.8,0.2,0.2],\"specular\":[0.4,0.4,0.4],"
     "\"shininess\":60},",
     ",\"bit_depth\":16,\"alpha\":true,\"encoding\":\"srgb\""},
};
static const char *const scene_names[] = {"example 8-bit RGB", "sRGB 4x4 samples 8-bit RGB",
                                          "sRGB 16-bit RGBA"};

int main(int argc, char **argv)
{
    int reps = argc > 1 ? atoi(argv[1]) : 5;
    if (reps < 1) reps = 1;
    bool shortlist = argc > 2 && !strcmp(argv[2], "short");
    static const int filters[] = {PNG_FILTER_NONE, PNG_FILTER_SUB, PNG_FILTER_UP, PNG_FILTER_PAETH,
                                  PNG_ALL_FILTERS};
    static const char *const fnames[] = {"NONE", "SUB", "UP", "PAETH", "ALL"};
    static const int strategies[] = {Z_DEFAULT_STRATEGY, Z_RLE};
    static const char *const snames[] = {"default", "RLE"};
    static const int sizes[] = {512, 1024};
    for (size_t sc = 0; sc < sizeof scenes / sizeof scenes[0]; sc++)
        for (size_t si = 0; si < 2; si++) {
            char json[2048];
            snprintf(json, sizeof json, "%s\"image\":{\"width\":%d,\"height\":%d%s}}", scenes[sc][0],
                     sizes[si], sizes[si], scenes[sc][1]);
            struct limits lim = limits_default();
            struct scene s;
            struct problem pb = {0};
            if (scene_parse(json, strlen(json), SCENE_FOR_RENDER, &lim, &s, &pb)) {
                fprintf(stderr, "scene: %s\n", pb.detail);
                return 1;
            }
            size_t nb = phong_image_bytes(&s.core);
            void *px = mem_alloc(nb);
            double t0 = now();
            phong_render(&s.core, PHONG_PATH_AUTO, 1, px, NULL);
            double shade = now() - t0;
            printf("\n## %s, %dx%d: raw %zu bytes, shading %.2f ms (1 thread)\n",
                   scene_names[sc], sizes[si], sizes[si], nb, shade * 1e3);
            printf("%-8s %-6s %5s %10s %9s\n", "strategy", "filter", "level", "bytes", "ms");
            struct pngout_image im = {px, s.core.image.width, s.core.image.height,
                                      s.core.image.bit_depth, s.core.image.alpha,
                                      s.core.image.encoding == PHONG_ENCODING_SRGB};
            for (size_t st = 0; st < 2; st++)
                for (size_t f = 0; f < 5; f++)
                    for (int level = 0; level <= 9; level++) {
                        if (st == 1 && level != 1) continue; /* RLE ignores the level */
                        if (shortlist && (f > 2 || level == 0 || level > 6)) continue;
                        struct pngout_params pp = {level, filters[f], strategies[st]};
                        double t[32];
                        size_t len = 0;
                        for (int r = 0; r < reps && r < 32; r++) {
                            char *png;
                            double a = now();
                            if (pngout_encode(&im, &pp, &png, &len)) return 1;
                            t[r] = now() - a;
                            mem_free(png);
                        }
                        int n = reps < 32 ? reps : 32;
                        qsort(t, (size_t)n, sizeof t[0], cmp);
                        printf("%-8s %-6s %5d %10zu %9.2f\n", snames[st], fnames[f], level, len,
                               t[n / 2] * 1e3);
                    }
            mem_free(px);
            scene_free(&s);
        }
    return 0;
}
