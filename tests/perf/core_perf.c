/* core_perf.c -- the shading core's own timing harness (not a test, not the
 * benchmark): median of R runs in one process, wall and CPU time, for the
 * DOUBLE and FLOAT paths at 256^2, 512^2, 1024^2 with 1 and 2 threads, and
 * phong_shade_points on 1e6 points. The scene is the default-like one of
 * tests/unit/test_phong.c's timing(): ambient 0.2, a directional light from
 * the eye, a point light at (3, 3, 3), specular 0.5, shininess 30.
 *
 *   core_perf               the table
 *   core_perf one PATH SIZE THREADS REPS [SAMPLES [srgb]]   one configuration (for callgrind)
 *   core_perf points N REPS
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "util/alloc.h"
#include "phong.h"

static struct phong_light lights[3];

static void scene(struct phong_scene *s, uint32_t n)
{
    memset(s, 0, sizeof *s);
    memset(lights, 0, sizeof lights);
    s->radius = 1;
    for (int c = 0; c < 3; c++) {
        s->material.ambient[c] = 0.2;
        s->material.diffuse[c] = 0.8;
        s->material.specular[c] = 0.5;
        lights[0].color[c] = 0.2;
        lights[1].diffuse[c] = lights[1].specular[c] = 1;
        lights[2].diffuse[c] = lights[2].specular[c] = 1;
        lights[2].position[c] = 3;
    }
    s->material.shininess = 30;
    lights[0].type = PHONG_LIGHT_AMBIENT;
    lights[1].type = PHONG_LIGHT_DIRECTIONAL;
    lights[1].direction[2] = -4;
    lights[2].type = PHONG_LIGHT_POINT;
    lights[2].attenuation[0] = 1;
    lights[2].cutoff = lights[1].cutoff = 180;
    s->lights = lights;
    s->nlights = 3;
    s->camera.projection = PHONG_PERSPECTIVE;
    s->camera.eye[2] = 4;
    s->camera.up[1] = 1;
    s->camera.fov = 45;
    s->camera.view_height = 2.5;
    s->specular_model = PHONG_MODEL_PHONG;
    s->local_viewer = true;
    s->image.width = s->image.height = n;
    s->image.samples = 1;
    s->image.bit_depth = 8;
    s->image.region[2] = s->image.region[3] = n;
}

static double now(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmpd);
    return v[n / 2];
}

static void time_render(enum phong_path path, uint32_t n, unsigned th, int reps, uint32_t k, int srgb)
{
    struct phong_scene s;
    scene(&s, n);
    s.image.samples = k;
    s.image.encoding = srgb ? PHONG_ENCODING_SRGB : PHONG_ENCODING_LINEAR;
    void *img = mem_alloc(phong_image_bytes(&s));
    double wall[64], cpu[64];
    struct phong_render_info info = {0};
    (void)th; /* the core renders on this thread; splitting is the pipeline's */
    phong_render(&s, path, img, &info); /* warm */
    for (int r = 0; r < reps; r++) {
        double t0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_PROCESS_CPUTIME_ID);
        phong_render(&s, path, img, &info);
        wall[r] = now(CLOCK_MONOTONIC) - t0;
        cpu[r] = now(CLOCK_PROCESS_CPUTIME_ID) - c0;
    }
    double w = median(wall, reps), c = median(cpu, reps);
    printf("%-6s %4u^2 k=%u %s %u thr: wall %8.3f ms  cpu %8.3f ms  %6.2f ns/covered px (cpu)  [%llu shaded]\n",
           phong_path_name(info.path), n, k, srgb ? "srgb" : "lin", th, w * 1e3, c * 1e3, c * 1e9 / (double)info.pixels_shaded,
           (unsigned long long)info.pixels_shaded);
    mem_free(img);
}

static void time_points(size_t n, int reps)
{
    struct phong_scene s;
    scene(&s, 16);
    double(*p)[3] = mem_alloc(sizeof(double[3]) * n);
    double(*rgb)[3] = mem_alloc(sizeof(double[3]) * n);
    srand(1);
    for (size_t k = 0; k < n; k++)
        for (int c = 0; c < 3; c++) p[k][c] = 2.0 * rand() / RAND_MAX - 1 + (c == 2 ? 0.01 : 0);
    double wall[64], cpu[64];
    for (int r = 0; r < reps; r++) {
        double t0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_PROCESS_CPUTIME_ID);
        phong_shade_points(&s, (const double(*)[3])p, n, rgb, NULL, NULL);
        wall[r] = now(CLOCK_MONOTONIC) - t0;
        cpu[r] = now(CLOCK_PROCESS_CPUTIME_ID) - c0;
    }
    printf("points %zu: wall %.1f ms, cpu %.1f ms (median of %d)\n", n, median(wall, reps) * 1e3,
           median(cpu, reps) * 1e3, reps);
    mem_free(p);
    mem_free(rgb);
}

int main(int argc, char **argv)
{
    if (argc >= 6 && strcmp(argv[1], "one") == 0) {
        enum phong_path p = strcmp(argv[2], "float") == 0 ? PHONG_PATH_FLOAT : PHONG_PATH_DOUBLE;
        time_render(p, (uint32_t)atoi(argv[3]), (unsigned)atoi(argv[4]), atoi(argv[5]),
                    argc > 6 ? (uint32_t)atoi(argv[6]) : 1, argc > 7 && strcmp(argv[7], "srgb") == 0);
        return 0;
    }
    if (argc >= 4 && strcmp(argv[1], "points") == 0) {
        time_points((size_t)atol(argv[2]), atoi(argv[3]));
        return 0;
    }
    int reps = argc > 1 ? atoi(argv[1]) : 9;
    if (reps < 1 || reps > 64) reps = 9;
    uint32_t sz[3] = {256, 512, 1024};
    for (int p = 1; p <= 2; p++)
        for (int k = 0; k < 3; k++)
            for (unsigned th = 1; th <= 2; th++) time_render((enum phong_path)p, sz[k], th, reps, 1, 0);
    time_points(1000000, reps < 5 ? reps : 5);
    return 0;
}
