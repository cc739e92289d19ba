/* worstcase.c -- how long a scene takes on one core, on each image path.
 *
 *   worstcase SCENE.json...
 *
 * Each scene is validated with the default limits (so only a scene the
 * daemon accepts is timed; its work, scene_work(), is printed), then
 * rendered on one thread with the FLOAT and the DOUBLE path. One line per
 * scene and path: "work W path P (used U) cpu_s C wall_s S". The figures
 * for tests/RELIABILITY.md (tests/reliability/worstcase.sh). Not part of
 * the product.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "phong.h"
#include "scene.h"
#include "util/alloc.h"

static double clk(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    int rc = 0;
    for (int a = 1; a < argc; a++) {
        FILE *f = fopen(argv[a], "rb");
        if (!f) {
            perror(argv[a]);
            return 2;
        }
        static char buf[1 << 20];
        size_t n = fread(buf, 1, sizeof buf, f);
        fclose(f);
        struct limits lim = limits_default();
        struct scene sc;
        struct problem pb = {0};
        if (scene_parse(buf, n, SCENE_FOR_RENDER, &lim, &sc, &pb) != 0) {
            printf("%s: refused: %d %s\n", argv[a], pb.status, pb.detail);
            rc = 1;
            continue;
        }
        uint64_t work = scene_work(&sc, SCENE_FOR_RENDER);
        void *px = mem_alloc(phong_image_bytes(&sc.core));
        enum phong_path paths[2] = {PHONG_PATH_FLOAT, PHONG_PATH_DOUBLE};
        for (int p = 0; p < 2; p++) {
            struct phong_render_info info;
            double c0 = clk(CLOCK_PROCESS_CPUTIME_ID), w0 = clk(CLOCK_MONOTONIC);
            phong_render(&sc.core, paths[p], px, &info);
            double c1 = clk(CLOCK_PROCESS_CPUTIME_ID), w1 = clk(CLOCK_MONOTONIC);
            printf("%s: work %llu path %s (used %s) cpu_s %.2f wall_s %.2f\n", argv[a],
                   (unsigned long long)work, phong_path_name(paths[p]), phong_path_name(info.path),
                   c1 - c0, w1 - w0);
            fflush(stdout);
        }
        mem_free(px);
        scene_free(&sc);
    }
    return rc;
}
