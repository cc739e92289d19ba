/* bench_core.c -- in-process timing and error of the core's paths, and the error
 * of any PNG against the same MPFR reference. Driven by bench/run.py; prints one
 * JSON object per measurement on stdout.
 *
 *   bench_core render SCENE.json [--runs N] [--ref-dir D] [--budget B] [--paths LIST]
 *   bench_core compare SCENE.json IMAGE.png [--ref-dir D] [--budget B]
 *   bench_core points SCENE.json [--n-err N] [--n-time N] [--runs N]
 *
 * The reference (ref_render of tests/ref) is computed once per scene JSON and
 * cached in D (default build/bench/ref) under a hash of the JSON text, the row
 * step and $BENCH_REF_SALT (mk/bench.mk passes a hash of the reference's source).
 * When a whole image would cost more than B sample-light evaluations of the
 * reference (an sRGB image counts 8 more lights), only every step-th row is computed (rows step/2, step/2 + step, ...,
 * step the smallest power of two that fits B): every error figure is then over
 * those rows, and the JSON says so ("step"). Two forked workers share the rows
 * (MPFR is not thread-safe, a process is).
 *
 * Pixel classes, for every contestant alike: "edge" = the centre ray passes
 * within 1.5 pixel footprints of the silhouette (where a polygonal, un-antialiased
 * or differently sampled renderer legitimately differs); "interior" = the rest.
 * For the core paths the contract's own verdict is computed too: every channel
 * within 1 LSB and >= 99.9 % equal, ref_pixel_near_silhouette() pixels excepted.
 * Not part of the product.
 */
#include <errno.h>
#include <math.h>
#include <png.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "util/alloc.h"
#include "util/pool.h"
#include "output/pipeline.h"
#include "service/config.h"
#include "phong.h"
#include "problem.h"
#include "ref/ref_mpfr.h"
#include "scene.h"
#include "textbook.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    if (b) {
        b[n] = 0;
        *len = (size_t)n;
    }
    return b;
}

static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++) h = (h ^ c[i]) * 1099511628211ull;
    return h;
}

/* ---- the scene, its reference and its pixel classes ---- */

struct bench {
    const char *path, *name;
    char *json;
    size_t jlen;
    struct scene sc;
    struct phong_scene s; /* whole image, region reset */
    uint32_t W, H, ch, bytes, step, nrows;
    uint32_t *rows;
    unsigned char *ref;  /* nrows * W * ch * bytes, phong_render's layout */
    unsigned char *cls;  /* nrows * W: bit 0 edge band, bit 1 contract silhouette */
    size_t rowbytes;
};

static const char *basename_of(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

static int bench_load(struct bench *b, const char *path)
{
    memset(b, 0, sizeof *b);
    b->path = path;
    b->name = basename_of(path);
    b->json = slurp(path, &b->jlen);
    if (!b->json) {
        fprintf(stderr, "bench_core: cannot read %s\n", path);
        return -1;
    }
    struct problem pb = {0};
    struct limits lim = limits_default();
    if (scene_parse(b->json, b->jlen, SCENE_FOR_RENDER, &lim, &b->sc, &pb) != 0) {
        fprintf(stderr, "bench_core: %s: %d %s at %s\n", path, pb.status, pb.detail, pb.pointer);
        return -1;
    }
    b->s = b->sc.core;
    b->W = b->s.image.width;
    b->H = b->s.image.height;
    b->s.image.region[0] = b->s.image.region[1] = 0;
    b->s.image.region[2] = b->W;
    b->s.image.region[3] = b->H;
    b->ch = b->s.image.alpha ? 4 : 3;
    b->bytes = b->s.image.bit_depth / 8;
    b->rowbytes = (size_t)b->W * b->ch * b->bytes;
    return 0;
}

/* The contract's centre ray of pixel (i, j) and how far (in pixel footprints)
 * it passes from the silhouette. */
static double edge_distance(const struct phong_scene *s, uint32_t i, uint32_t j)
{
    const struct phong_camera *c = &s->camera;
    double E[3], w[3], u[3], v[3], up[3];
    for (int k = 0; k < 3; k++) {
        E[k] = c->eye[k];
        w[k] = c->look_at[k] - c->eye[k];
        up[k] = c->up[k];
    }
    double wl = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    for (int k = 0; k < 3; k++) w[k] /= wl;
    u[0] = w[1] * up[2] - w[2] * up[1];
    u[1] = w[2] * up[0] - w[0] * up[2];
    u[2] = w[0] * up[1] - w[1] * up[0];
    double ul = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (int k = 0; k < 3; k++) u[k] /= ul;
    v[0] = u[1] * w[2] - u[2] * w[1];
    v[1] = u[2] * w[0] - u[0] * w[2];
    v[2] = u[0] * w[1] - u[1] * w[0];
    double a = (double)s->image.width / s->image.height;
    double x = 2.0 * (i + 0.5) / s->image.width - 1.0, y = 1.0 - 2.0 * (j + 0.5) / s->image.height;
    double O[3], D[3], fp;
    double CE[3];
    for (int k = 0; k < 3; k++) CE[k] = s->center[k] - E[k];
    double dist = sqrt(CE[0] * CE[0] + CE[1] * CE[1] + CE[2] * CE[2]);
    if (c->projection == PHONG_PERSPECTIVE) {
        double t = tan(c->fov * M_PI / 360.0);
        for (int k = 0; k < 3; k++) D[k] = w[k] + x * a * t * u[k] + y * t * v[k];
        double dl = sqrt(D[0] * D[0] + D[1] * D[1] + D[2] * D[2]);
        for (int k = 0; k < 3; k++) {
            D[k] /= dl;
            O[k] = E[k];
        }
        fp = 2.0 * t * dist / s->image.height;
    } else {
        double h = c->view_height / 2.0;
        for (int k = 0; k < 3; k++) {
            O[k] = E[k] + x * a * h * u[k] + y * h * v[k];
            D[k] = w[k];
        }
        fp = c->view_height / s->image.height;
    }
    double OC[3];
    for (int k = 0; k < 3; k++) OC[k] = s->center[k] - O[k];
    double cr[3] = {OC[1] * D[2] - OC[2] * D[1], OC[2] * D[0] - OC[0] * D[2],
                    OC[0] * D[1] - OC[1] * D[0]};
    double dline = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
    return fabs(dline - s->radius) / fp;
}

static int mkdirs(const char *p)
{
    char buf[4096];
    snprintf(buf, sizeof buf, "%s", p);
    for (char *q = buf + 1; *q; q++) {
        if (*q == '/') {
            *q = 0;
            mkdir(buf, 0755);
            *q = '/';
        }
    }
    return mkdir(buf, 0755) == 0 || errno == EEXIST ? 0 : -1;
}

/* Computes (or reads from the cache) the reference rows. */
static int bench_ref(struct bench *b, const char *dir, double budget)
{
    const struct phong_image *im = &b->s.image;
    /* the reference's cost per row, in sample-light evaluations; its exact sRGB
     * transfer costs about as much as eight lights */
    double per_row = (double)b->W * im->samples * im->samples *
                     ((double)(b->s.nlights ? b->s.nlights : 1) + (im->encoding == PHONG_ENCODING_SRGB ? 8 : 0));
    b->step = 1;
    while ((double)b->H / b->step * per_row > budget && b->step < b->H) b->step *= 2;
    b->nrows = 0;
    b->rows = malloc(sizeof(uint32_t) * (b->H / b->step + 1));
    for (uint32_t j = b->step / 2; j < b->H; j += b->step) b->rows[b->nrows++] = j;
    size_t total = (size_t)b->nrows * b->rowbytes, ctotal = (size_t)b->nrows * b->W;
    const char *salt = getenv("BENCH_REF_SALT");
    uint64_t h = fnv(1469598103934665603ull, b->json, b->jlen);
    h = fnv(h, &b->step, sizeof b->step);
    if (salt) h = fnv(h, salt, strlen(salt));
    char file[4200];
    snprintf(file, sizeof file, "%s/%016llx.ref", dir, (unsigned long long)h);
    b->ref = malloc(total);
    b->cls = malloc(ctotal);
    FILE *f = fopen(file, "rb");
    if (f) {
        int ok = fread(b->ref, 1, total, f) == total && fread(b->cls, 1, ctotal, f) == ctotal;
        fclose(f);
        if (ok) return 1;
    }
    /* two forked workers, rows interleaved, into shared memory */
    unsigned char *shr = mmap(NULL, total + ctotal, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (shr == MAP_FAILED) return -1;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    int nw = ncpu > 1 ? (int)(ncpu < 8 ? ncpu : 8) : 1;
    pid_t pids[8];
    for (int w = 0; w < nw; w++) {
        pids[w] = fork();
        if (pids[w] == 0) {
            struct phong_scene rs = b->s;
            for (uint32_t r = (uint32_t)w; r < b->nrows; r += (uint32_t)nw) {
                uint32_t j = b->rows[r];
                rs.image.region[0] = 0;
                rs.image.region[1] = j;
                rs.image.region[2] = b->W;
                rs.image.region[3] = 1;
                ref_render(&rs, shr + (size_t)r * b->rowbytes);
                for (uint32_t i = 0; i < b->W; i++) {
                    unsigned char c = 0;
                    if (edge_distance(&b->s, i, j) < 1.5) {
                        c |= 1;
                        if (ref_pixel_near_silhouette(&b->s, i, j)) c |= 2;
                    }
                    shr[total + (size_t)r * b->W + i] = c;
                }
            }
            _exit(0);
        }
    }
    int bad = 0;
    for (int w = 0; w < nw; w++) {
        int st;
        if (pids[w] < 0 || waitpid(pids[w], &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st)) bad = 1;
    }
    if (bad) return -1;
    memcpy(b->ref, shr, total);
    memcpy(b->cls, shr + total, ctotal);
    munmap(shr, total + ctotal);
    mkdirs(dir);
    char tmp[4300];
    snprintf(tmp, sizeof tmp, "%s.%d", file, (int)getpid());
    f = fopen(tmp, "wb");
    if (f) {
        int ok = fwrite(b->ref, 1, total, f) == total && fwrite(b->cls, 1, ctotal, f) == ctotal;
        if (fclose(f) == 0 && ok) rename(tmp, file);
        else remove(tmp);
    }
    return 0;
}

/* ---- error of an image (phong_render's layout, full image) ---- */

struct err {
    unsigned max_lsb, edge_max, contract_max;
    uint64_t n, exact, edge_n, contract_n, contract_exact;
    double sum_lsb;
};

static unsigned sample_at(const struct bench *b, const unsigned char *row, uint32_t i, uint32_t c)
{
    size_t k = (size_t)i * b->ch + c;
    if (b->bytes == 2) {
        uint16_t v;
        memcpy(&v, row + 2 * k, 2);
        return v;
    }
    return row[k];
}

/* img_row(j) returns the row j of the contestant's image in the same layout. */
static void compare_rows(const struct bench *b, const unsigned char *(*img_row)(const void *, uint32_t),
                         const void *ctx, struct err *e)
{
    memset(e, 0, sizeof *e);
    for (uint32_t r = 0; r < b->nrows; r++) {
        uint32_t j = b->rows[r];
        const unsigned char *ref = b->ref + (size_t)r * b->rowbytes, *got = img_row(ctx, j);
        for (uint32_t i = 0; i < b->W; i++) {
            unsigned cl = b->cls[(size_t)r * b->W + i];
            /* a pixel transparent in both: its colour is not seen */
            bool clear = b->ch == 4 && sample_at(b, ref, i, 3) == 0 && sample_at(b, got, i, 3) == 0;
            for (uint32_t c = 0; c < b->ch; c++) {
                if (clear && c < 3) continue;
                unsigned x = sample_at(b, ref, i, c), y = sample_at(b, got, i, c);
                unsigned d = x > y ? x - y : y - x;
                if (!(cl & 2)) {
                    e->contract_n++;
                    e->contract_exact += d == 0;
                    if (d > e->contract_max) e->contract_max = d;
                }
                if (cl & 1) {
                    e->edge_n++;
                    if (d > e->edge_max) e->edge_max = d;
                } else {
                    e->n++;
                    e->exact += d == 0;
                    e->sum_lsb += d;
                    if (d > e->max_lsb) e->max_lsb = d;
                }
            }
        }
    }
}

static void print_err(const struct err *e)
{
    printf("\"max_lsb\": %u, \"exact_frac\": %.6f, \"mean_lsb\": %.4g, \"edge_max\": %u, "
           "\"edge_values\": %llu, \"values\": %llu, \"contract_ok\": %s",
           e->max_lsb, e->n ? (double)e->exact / e->n : 1.0, e->n ? e->sum_lsb / e->n : 0.0,
           e->edge_max, (unsigned long long)e->edge_n, (unsigned long long)e->n,
           e->contract_max <= 1 && e->contract_exact >= 0.999 * e->contract_n ? "true" : "false");
}

struct buf_ctx {
    const unsigned char *px;
    size_t rowbytes;
};

static const unsigned char *buf_row(const void *ctx, uint32_t j)
{
    const struct buf_ctx *c = ctx;
    return c->px + (size_t)j * c->rowbytes;
}

/* ---- commands ---- */

static const char *opt(int argc, char **argv, const char *name, const char *def)
{
    for (int i = 0; i + 1 < argc; i++)
        if (!strcmp(argv[i], name)) return argv[i + 1];
    return def;
}

static int cmd_render(int argc, char **argv)
{
    struct bench b;
    if (argc < 3 || bench_load(&b, argv[2]) != 0) return 2;
    int runs = atoi(opt(argc, argv, "--runs", "5"));
    const char *dir = opt(argc, argv, "--ref-dir", "build/bench/ref");
    double budget = atof(opt(argc, argv, "--budget", "4e6"));
    const char *paths = opt(argc, argv, "--paths", "textbook:1,double:1,float:1,auto:1,auto:2");
    double t0 = now();
    int cached = bench_ref(&b, dir, budget);
    if (cached < 0) {
        fprintf(stderr, "bench_core: reference failed for %s\n", b.path);
        return 1;
    }
    printf("{\"kind\": \"ref\", \"scene\": \"%s\", \"size\": %u, \"step\": %u, \"rows\": %u, "
           "\"cached\": %s, \"seconds\": %.3f}\n",
           b.name, b.W, b.step, b.nrows, cached ? "true" : "false", now() - t0);
    fflush(stdout);
    size_t bytes = phong_image_bytes(&b.s);
    unsigned char *px = malloc(bytes);
    char list[512];
    snprintf(list, sizeof list, "%s", paths);
    for (char *tok = strtok(list, ","); tok; tok = strtok(NULL, ",")) {
        char name[32];
        unsigned threads = 1;
        if (sscanf(tok, "%31[a-z]:%u", name, &threads) < 1) continue;
        bool tb = !strcmp(name, "textbook");
        enum phong_path p = !strcmp(name, "double") ? PHONG_PATH_DOUBLE
                            : !strcmp(name, "float") ? PHONG_PATH_FLOAT : PHONG_PATH_AUTO;
        double *t = malloc(sizeof(double) * (size_t)(runs + 1));
        struct phong_render_info info = {0};
        int n = 0;
        /* the product's split: the pipeline's row stage over a pool made
         * beforehand, as the daemon's is */
        struct pool *pool = !tb && threads > 1 ? pool_create(threads - 1) : NULL;
        struct pipeline_job job = pipeline_job_default();
        job.scene = &b.s;
        job.path = p;
        job.threads = threads;
        job.pool = pool;
        for (int r = -1; r < runs; r++) { /* r = -1: the warm-up run */
            double a = now();
            if (tb) textbook_render(&b.s, px);
            else pipeline_render_rows(&job, 0, b.s.image.region[3], px, 0, &info);
            double d = now() - a;
            /* a run of more than 0.3 s is warm after its first milliseconds:
             * it counts, and the slow configurations cost one run less */
            if (r >= 0 || d > 0.3) t[n++] = d;
            if (r == -1 && d > 0.3) r++;
        }
        pool_destroy(pool);
        qsort(t, (size_t)n, sizeof(double), cmpd);
        struct buf_ctx bc = {px, b.rowbytes};
        struct err e;
        compare_rows(&b, buf_row, &bc, &e);
        printf("{\"kind\": \"core\", \"scene\": \"%s\", \"size\": %u, \"path\": \"%s\", "
               "\"used\": \"%s\", \"threads\": %u, \"runs\": %d, \"median_ms\": %.4f, "
               "\"min_ms\": %.4f, \"step\": %u, ",
               b.name, b.W, name, tb ? "textbook" : phong_path_name(info.path), tb ? 1 : threads, n,
               t[n / 2] * 1e3, t[0] * 1e3, b.step);
        print_err(&e);
        printf("}\n");
        fflush(stdout);
        free(t);
    }
    free(px);
    return 0;
}

/* a PNG decoded with libpng into phong_render's layout (host-order 16 bit) */
static unsigned char *read_png(const char *path, uint32_t *w, uint32_t *h, uint32_t *ch, uint32_t *bytes)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    unsigned char *volatile out = NULL;
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, NULL);
        fclose(f);
        free(out);
        return NULL;
    }
    png_init_io(png, f);
    png_read_info(png, info);
    png_set_expand(png);
    png_set_gray_to_rgb(png);
    if (png_get_bit_depth(png, info) == 16) png_set_swap(png); /* to host (little-endian) order */
    png_read_update_info(png, info);
    *w = png_get_image_width(png, info);
    *h = png_get_image_height(png, info);
    *ch = png_get_channels(png, info);
    *bytes = png_get_bit_depth(png, info) / 8;
    size_t rb = png_get_rowbytes(png, info);
    out = malloc(rb * *h);
    png_bytep *rows = malloc(sizeof(png_bytep) * *h);
    for (uint32_t j = 0; j < *h; j++) rows[j] = out + rb * j;
    png_read_image(png, rows);
    png_read_end(png, NULL);
    png_destroy_read_struct(&png, &info, NULL);
    free(rows);
    fclose(f);
    return out;
}

static int cmd_compare(int argc, char **argv)
{
    struct bench b;
    if (argc < 4 || bench_load(&b, argv[2]) != 0) return 2;
    const char *dir = opt(argc, argv, "--ref-dir", "build/bench/ref");
    double budget = atof(opt(argc, argv, "--budget", "4e6"));
    if (bench_ref(&b, dir, budget) < 0) return 1;
    uint32_t w, h, ch, bytes;
    unsigned char *px = read_png(argv[3], &w, &h, &ch, &bytes);
    if (!px || w != b.W || h != b.H || ch != b.ch || bytes != b.bytes) {
        printf("{\"kind\": \"compare\", \"image\": \"%s\", \"error\": \"unreadable or wrong format "
               "(%ux%u, %u channels, %u bytes; want %ux%u, %u, %u)\"}\n",
               argv[3], w, h, ch, bytes, b.W, b.H, b.ch, b.bytes);
        return 1;
    }
    struct buf_ctx bc = {px, (size_t)w * ch * bytes};
    struct err e;
    compare_rows(&b, buf_row, &bc, &e);
    printf("{\"kind\": \"compare\", \"scene\": \"%s\", \"size\": %u, \"step\": %u, ", b.name, b.W, b.step);
    print_err(&e);
    printf("}\n");
    free(px);
    return 0;
}

static uint64_t rng = 0x9E3779B97F4A7C15ull;
static double urand(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

static int cmd_points(int argc, char **argv)
{
    struct bench b;
    if (argc < 3 || bench_load(&b, argv[2]) != 0) return 2;
    size_t nerr = (size_t)atol(opt(argc, argv, "--n-err", "2000"));
    size_t ntime = (size_t)atol(opt(argc, argv, "--n-time", "1000000"));
    int runs = atoi(opt(argc, argv, "--runs", "5"));
    size_t n = nerr > ntime ? nerr : ntime;
    double(*p)[3] = malloc(sizeof(double[3]) * n);
    double(*rgb)[3] = malloc(sizeof(double[3]) * n);
    for (size_t i = 0; i < n; i++) {
        /* a uniform direction, at 0.5 r .. 2 r from the centre */
        double z = 2 * urand() - 1, phi = 2 * M_PI * urand(), s = sqrt(1 - z * z);
        double rr = b.s.radius * (0.5 + 1.5 * urand());
        p[i][0] = b.s.center[0] + rr * s * cos(phi);
        p[i][1] = b.s.center[1] + rr * s * sin(phi);
        p[i][2] = b.s.center[2] + rr * z;
    }
    double *t = malloc(sizeof(double) * (size_t)(runs + 1));
    int k = 0;
    for (int r = -1; r < runs; r++) {
        double a = now();
        phong_shade_points(&b.s, (const double(*)[3])p, ntime, rgb, NULL, NULL);
        if (r >= 0) t[k++] = now() - a;
    }
    qsort(t, (size_t)k, sizeof(double), cmpd);
    double nexp = b.s.material.shininess;
    for (size_t l = 0; l < b.s.nlights; l++)
        if (b.s.lights[l].type == PHONG_LIGHT_SPOT && b.s.lights[l].exponent > nexp) nexp = b.s.lights[l].exponent;
    double scale_n = nexp > 1e6 ? sqrt(nexp / 1e6) : 1.0;
    phong_shade_points(&b.s, (const double(*)[3])p, nerr, rgb, NULL, NULL);
    double worst = 0;
    for (size_t i = 0; i < nerr; i++) {
        double ref[3];
        ref_shade_point(&b.s, p[i], ref, NULL);
        for (int c = 0; c < 3; c++) {
            double bound = 1e-12 * (fabs(ref[c]) > 1 ? fabs(ref[c]) : 1.0) * scale_n;
            double e = fabs(rgb[i][c] - ref[c]) / bound;
            if (e > worst) worst = e;
        }
    }
    printf("{\"kind\": \"points\", \"scene\": \"%s\", \"n_time\": %zu, \"runs\": %d, "
           "\"median_ms\": %.4f, \"n_err\": %zu, \"max_scaled_err\": %.4g}\n",
           b.name, ntime, k, t[k / 2] * 1e3, nerr, worst);
    free(t);
    free(p);
    free(rgb);
    return 0;
}

/* the reference rows as a binary PPM (8 bit: the high byte of 16-bit samples) */
static int cmd_refppm(int argc, char **argv)
{
    struct bench b;
    if (argc < 4 || bench_load(&b, argv[2]) != 0) return 2;
    if (bench_ref(&b, opt(argc, argv, "--ref-dir", "build/bench/ref"),
                  atof(opt(argc, argv, "--budget", "4e6"))) < 0)
        return 1;
    FILE *f = fopen(argv[3], "wb");
    if (!f) return 1;
    fprintf(f, "P6\n%u %u\n255\n", b.W, b.nrows);
    for (uint32_t r = 0; r < b.nrows; r++)
        for (uint32_t i = 0; i < b.W; i++)
            for (uint32_t c = 0; c < 3; c++) {
                unsigned v = sample_at(&b, b.ref + (size_t)r * b.rowbytes, i, c);
                fputc((int)(b.bytes == 2 ? v >> 8 : v), f);
            }
    return fclose(f) == 0 ? 0 : 1;
}

/* bench_core answer SCENE --formats png16,exr16,exr32 --threads T --runs R:
 * the whole answer in process (pipeline_run: render and encode, on T
 * threads of a pool made beforehand and with the daemon's allocator setting,
 * mem_keep_freed), per format, for the
 * EXR-against-16-bit-PNG row: one JSON line per format, median of R runs
 * after a warm-up, the shade and encode split from the pipeline's stats. */
static int cmd_answer(int argc, char **argv)
{
    struct bench b;
    mem_keep_freed(); /* the allocator as phongd's: freed buffers stay for the next answer */
    if (argc < 3 || bench_load(&b, argv[2]) != 0) return 2;
    int runs = atoi(opt(argc, argv, "--runs", "5"));
    unsigned threads = (unsigned)atoi(opt(argc, argv, "--threads", "2"));
    char list[256];
    snprintf(list, sizeof list, "%s", opt(argc, argv, "--formats", "png16,exr16,exr32"));
    struct pool *pool = threads > 1 ? pool_create(threads - 1) : NULL;
    if (runs < 1) runs = 1;
    for (char *tok = strtok(list, ","); tok; tok = strtok(NULL, ",")) {
        bool exr = !strncmp(tok, "exr", 3);
        unsigned bits = (unsigned)atoi(tok + 3);
        if ((exr && bits != 16 && bits != 32) || (!exr && (strncmp(tok, "png", 3) || (bits != 8 && bits != 16))))
            continue;
        struct phong_scene s = b.s;
        s.image.bit_depth = bits;
        struct pipeline_job job = pipeline_job_default();
        job.format = exr ? PIPELINE_EXR : PIPELINE_PNG;
        job.scene = &s;
        job.threads = threads;
        job.pool = pool;
        double *t = malloc(sizeof(double) * (size_t)runs), *sh = malloc(sizeof(double) * (size_t)runs);
        size_t bytes = 0;
        int n = 0;
        for (int r = -1; r < runs; r++) {
            char *body = NULL;
            size_t len = 0;
            struct pipeline_stats st;
            double a = now();
            enum pipeline_result pr = pipeline_run(&job, &body, &len, &st);
            double d = now() - a;
            free(body);
            if (pr != PIPELINE_DONE) {
                fprintf(stderr, "bench_core answer %s %s: %s\n", b.name, tok, pipeline_result_detail(pr));
                return 1;
            }
            bytes = len;
            if (r >= 0) {
                sh[n] = st.shade_seconds;
                t[n++] = d;
            }
        }
        qsort(t, (size_t)n, sizeof(double), cmpd);
        qsort(sh, (size_t)n, sizeof(double), cmpd);
        printf("{\"kind\": \"answer\", \"scene\": \"%s\", \"size\": %u, \"format\": \"%s\", "
               "\"threads\": %u, \"runs\": %d, \"median_ms\": %.4f, \"min_ms\": %.4f, "
               "\"shade_median_ms\": %.4f, \"bytes\": %zu}\n",
               b.name, b.W, tok, threads, n, t[n / 2] * 1e3, t[0] * 1e3, sh[n / 2] * 1e3, bytes);
        fflush(stdout);
        free(t);
        free(sh);
    }
    pool_destroy(pool);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 4 && !strcmp(argv[1], "refppm")) return cmd_refppm(argc, argv);
    if (argc >= 3 && !strcmp(argv[1], "render")) return cmd_render(argc, argv);
    if (argc >= 4 && !strcmp(argv[1], "compare")) return cmd_compare(argc, argv);
    if (argc >= 3 && !strcmp(argv[1], "points")) return cmd_points(argc, argv);
    if (argc >= 3 && !strcmp(argv[1], "answer")) return cmd_answer(argc, argv);
    fprintf(stderr, "usage: bench_core render|compare|points|answer SCENE.json [IMAGE.png] [options]\n");
    return 2;
}
