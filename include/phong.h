/* phong.h -- the shading core: one sphere, its material, its lights, Phong-shaded.
 *
 * Pure computation: no I/O, no JSON, no HTTP, no allocation in the per-pixel
 * loop. It trusts its input: a scene that scene_parse() accepted (every default
 * filled in, every range checked). The formulas, defaults and accuracy bounds
 * are those of the contract, api/scene-v1.1.md; api/CHOICES.md lists what the
 * contract leaves open and what this core does there.
 *
 * USAGE
 *
 *   struct phong_scene s = ...;            // validated, see scene.h
 *   // intensities at points (radially projected onto the sphere):
 *   phong_shade_points(&s, pts, n, rgb, NULL);
 *   // an image (or the region s.image.region of it):
 *   void *px = malloc(phong_image_bytes(&s));
 *   struct phong_render_info info;
 *   phong_render(&s, PHONG_PATH_AUTO, 4, px, &info);
 *
 * UNITS. Angles (fov, cutoff) in degrees; positions and lengths in world units;
 * colours and intensities linear, unbounded above (clamped to [0, 1] only for
 * the clamped outputs).
 *
 * ERROR BOUNDS (the contract's). Points: every channel within
 * 1e-12 * max(1, |value|) * max(1, sqrt(n / 1e6)) of the exact value, n the
 * largest of shininess and the spot exponents. Images: every channel within
 * 1 LSB of the correctly rounded value and >= 99.9 % equal to it, pixels whose
 * ray passes within 1e-6 * r of the silhouette excepted.
 *
 * NUMERICS (why the bounds hold; details in src/core/phong_shade.c). Everything is
 * relative to the centre C. A pixel ray is anchored where it crosses
 * look_at's plane, so its offset from C comes from the small screen offsets,
 * and it meets the sphere by the stable form of Haines, Guenther and
 * Akenine-Moeller (Ray Tracing Gems, 2019): the error scales with
 * |look_at - C| / r, not with the eye's distance (radius 1 at distance 1e8
 * renders exactly). s^n is exp(n log1p(-(1 - s))) with 1 - s computed
 * directly (|R - V|^2 / 2, |N - H|^2 / 2, and |L + S|^2 / 2 for the spot
 * cone), because s^n has condition number n near s = 1; an integer exponent
 * up to 65536 is taken by binary powering instead (relative error below
 * (n - 1) ulp, checked in the tests). Quantisation uses fma for the exact
 * product; 8-bit output looks the code up in per-process threshold tables
 * built from that same function (identical codes, tested). The DOUBLE path
 * renders in structure-of-arrays batches (src/core/phong_dbatch.c, vectorised):
 * the same operations as its scalar code in the same order, every branch a
 * per-lane select, the rare branches (a square outside (1e-290, 1e290), a
 * power below 1e-290, a non-integer exponent's libm exp/log1p) taken by
 * lane, so its bytes are the scalar code's (tested equal on random scenes);
 * only scenes with more than 64 contributing non-ambient lights or a radius
 * outside [1e-100, 1e100] keep the scalar loop. Both bounds are tested
 * against an independent MPFR reference (tests/ref/ref_mpfr.c) on the
 * contract's hard cases and random scenes (tests/unit/test_phong.c); how
 * close each path comes is in bench/RESULTS.md (`make bench`).
 */
#ifndef PHONGD_PHONG_H
#define PHONGD_PHONG_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* The light types: the one list. A new type is the contract's first
 * (api/scene-v1.1.md, api/openapi.yaml), then the core's (its constants in
 * phong__light_prep and its term in shade_light, src/core/phong_shade.c,
 * which define the DOUBLE path; the batched and float kernels, or their
 * gates phong__dbatch_ok and phong__fctx_init keeping it off them; the
 * points path, phong_points.c) and the scene reader's (its name, defaults
 * and keys in src/scene/scene.c's light tables). Nothing above the scene
 * layer knows the types. */
enum phong_light_type {
    PHONG_LIGHT_AMBIENT,
    PHONG_LIGHT_DIRECTIONAL,
    PHONG_LIGHT_POINT,
    PHONG_LIGHT_SPOT
};

/* One light. Members a type does not use are ignored (scene.c zeroes them). */
struct phong_light {
    enum phong_light_type type;
    double color[3];       /* ambient lights only */
    double position[3];    /* point, spot */
    double direction[3];   /* directional, spot; as given, not normalised, non-zero */
    double attenuation[3]; /* point, spot: kc, kl, kq >= 0, not all zero */
    double cutoff;         /* spot: degrees, in [0, 90] or exactly 180 */
    double exponent;       /* spot: >= 0 */
    double ambient[3], diffuse[3], specular[3]; /* directional, point, spot */
};

struct phong_material {
    double ambient[3], diffuse[3], specular[3], emission[3];
    double shininess; /* >= 0; x^0 = 1 for every x >= 0 */
};

enum phong_projection { PHONG_PERSPECTIVE, PHONG_ORTHOGRAPHIC };

struct phong_camera {
    enum phong_projection projection;
    double eye[3], look_at[3], up[3];
    double fov;         /* vertical, degrees, perspective only */
    double view_height; /* world units, orthographic only */
};

enum phong_specular_model { PHONG_MODEL_PHONG, PHONG_MODEL_BLINN_PHONG };
enum phong_encoding { PHONG_ENCODING_LINEAR, PHONG_ENCODING_SRGB };

struct phong_image {
    uint32_t width, height;  /* >= 1 */
    double background[3];    /* clamped to [0, 1] when written */
    uint32_t samples;        /* k in [1, 16]: k x k samples per pixel */
    uint32_t bit_depth;      /* 8 or 16 (phong_render); "exr" also 32 (phong_render_linear ignores it) */
    enum phong_encoding encoding;
    bool alpha;              /* RGBA, alpha = fraction of samples that hit */
    uint32_t region[4];      /* x, y, w, h inside the image (the whole image by default) */
};

struct phong_scene {
    double center[3];
    double radius;
    struct phong_material material;
    const struct phong_light *lights; /* nlights of them, owned by the caller */
    size_t nlights;
    struct phong_camera camera;
    enum phong_specular_model specular_model;
    bool local_viewer;
    struct phong_image image;
};

/* The unclamped sums of the contract's four terms at each point, each an
 * array of n triples owned by the caller. Any member may be NULL. */
struct phong_terms {
    double (*emission)[3];
    double (*ambient)[3];  /* sum over lights of ka * La (ambient lights' color included) */
    double (*diffuse)[3];
    double (*specular)[3];
};

/* Intensities at n points: rgb[i] = min(1, max(0, I)) at P = C + r norm(p[i] - C),
 * seen from the camera as the contract defines (two-sided, local or infinite
 * viewer; for the inside/outside rule O is E, or for an orthographic camera
 * the foot of P on the eye's plane). Evaluated in long double (64-bit
 * significand on x86-64) with the stable forms, rounded to double, so that
 * the rounding of the result itself dominates the error (tested against the
 * MPFR reference; the figures are bench/RESULTS.md's). No point may equal
 * the centre (scene.c rejects it). terms and any of its members may be
 * NULL. An eye exactly at the point (E = P, local viewer: no direction to
 * it) gives no specular term there for any light (contract 1.1). No
 * allocation; never fails; never NaN or inf (a term beyond the double range is DBL_MAX,
 * its rgb channel 1). From 65536 points on, the points are split over the
 * online CPUs (at most 8 threads; the same bits as one thread; a thread that
 * cannot start leaves its share to the caller). */
void phong_shade_points(const struct phong_scene *s, const double (*points)[3], size_t n,
                        double (*rgb)[3], const struct phong_terms *terms);

/* CANCELLATION. The _cancellable variants take a flag the caller owns and
 * may set from any thread (a deadline, a client gone): the core only reads
 * it, between points, rows and chunks of a row small enough that a set flag
 * is seen within well under 10 ms on any path and any image size. They then
 * return PHONG_CANCELLED and the output is unspecified (never to be sent).
 * With the flag NULL, or never set, they are exactly the plain functions:
 * the same bytes, the same bits. */
#define PHONG_CANCELLED 1

/* phong_shade_points(), stopping early when *cancel becomes non-zero.
 * Returns 0, or PHONG_CANCELLED (rgb and terms then unspecified). */
int phong_shade_points_cancellable(const struct phong_scene *s, const double (*points)[3],
                                   size_t n, double (*rgb)[3], const struct phong_terms *terms,
                                   const atomic_int *cancel);

/* Which arithmetic renders an image. AUTO lets phong_choose_path() decide. */
enum phong_path {
    PHONG_PATH_AUTO,
    PHONG_PATH_DOUBLE, /* double: the stable forms, holds the bound on every valid scene (batched,
                          vectorised where that is faster: the same bytes as its scalar loop) */
    PHONG_PATH_FLOAT   /* float, vectorisable: only where it provably holds the image bound */
};

/* "auto", "double", "float": for the Server-Timing header and the benchmark. */
const char *phong_path_name(enum phong_path p);

/* The cheapest path that holds the image bound for this scene, decided from
 * its conditioning. Both paths give the same bytes (FLOAT re-renders with
 * DOUBLE every pixel float could round differently), so this is about speed
 * only: FLOAT wherever it holds the bound, as it is the faster path on
 * nearly every scene it can take (bench/RESULTS.md, written by `make bench`,
 * times both paths on each bench scene), when all of: 8-bit output;
 * look_at within 4 r of the centre; for perspective the eye not within 1e-3 r
 * of the surface, for orthographic the eye plane at least 1.001 r from the
 * centre; |eye - look_at| and view_height at most 1e12 r; shininess (if any
 * light has specular) and every spot exponent 0 or in [1, 1e5]; point and
 * spot lights within 1e6 r of the centre, attenuation kc, kl r, kq r^2 each 0
 * or in [1e-12, 1e12]; every spot cutoff 180 or with 1 - cos(cutoff) >= 1e-3
 * (cutoff >= ~2.6 degrees); every nonzero material x light colour product in
 * [1e-8, 1e20]; at most 64 non-ambient lights. DOUBLE otherwise. Never
 * returns PHONG_PATH_AUTO. */
enum phong_path phong_choose_path(const struct phong_scene *s);

/* Bytes of the region's pixels: w * h * channels (3, or 4 with alpha) *
 * (bit_depth / 8). The caller checks the pixel limit before calling. */
size_t phong_image_bytes(const struct phong_scene *s);

struct phong_render_info {
    enum phong_path path;    /* the path actually used */
    uint64_t pixels_shaded;  /* pixels whose rays were traced (the rest were background fill) */
};

/* Renders s->image.region of the image into out: rows top to bottom, pixels
 * left to right, channels R, G, B (, A), each a uint8_t (8 bit) or a uint16_t in
 * host byte order (16 bit), already sRGB-encoded when asked and quantised as
 * round(value * (2^bits - 1)) of the exact product, half up. A pixel is the
 * mean of its k x k clamped samples (a missing sample counts as the clamped
 * background); with alpha, alpha = hits / k^2 and the colour is the mean of
 * the hitting samples only (the background, alpha 0, when none hits). A
 * region's pixels equal the same pixels of the full image bit for bit (and
 * do not depend on nthreads). Pixels outside the sphere's conservative
 * per-row span are a background fill. path AUTO means phong_choose_path(s);
 * FLOAT on a scene outside the float range renders with DOUBLE (info->path
 * says which). Uses up to nthreads threads (capped at 64; 1 = the calling
 * thread only; a render of fewer than 2^20 samples x non-ambient lights stays
 * on one). No allocation.
 * Returns 0, or -1 if a worker thread could not be started (out is then
 * unspecified). info may be NULL. Both paths are tested against the MPFR
 * reference (tests/unit/test_phong.c). */
int phong_render(const struct phong_scene *s, enum phong_path path, unsigned nthreads,
                 void *out, struct phong_render_info *info);

/* A parallel for that the caller lends the core, so that a render uses the
 * caller's threads instead of starting its own: it runs task(arg, i) once for
 * every i in [0, n), on the calling thread and at most width - 1 others at a
 * time, and returns when every task has returned. (src/util/pool.h's
 * pool_for has this shape.) */
typedef void phong_parallel_for(void *pool, unsigned n, unsigned width,
                                void (*task)(void *arg, unsigned i), void *arg);

/* How a render is run: on how many threads, and whose. */
struct phong_exec {
    unsigned threads;                 /* at most this many at once, the caller's included (0 = 1) */
    phong_parallel_for *parallel_for; /* NULL: the core starts and joins threads of its own */
    void *pool;                       /* handed to parallel_for */
    const atomic_int *cancel;         /* may be NULL: when it becomes non-zero the render
                                         stops early (PHONG_CANCELLED, as below) */
};

/* phong_render, run as ex says (NULL: on the calling thread alone). With a
 * lent parallel for, a render of 256^2 samples (one light) and more is split
 * over ex->threads; with threads of its own, only from 2^20 samples x lights,
 * since starting a thread costs more. The bytes are phong_render's whatever
 * the split. Returns 0, -1 if a thread of its own could not be started
 * (never with a lent parallel for), or PHONG_CANCELLED when ex->cancel was
 * set (out unspecified; every task has stopped when it returns). */
int phong_render_exec(const struct phong_scene *s, enum phong_path path, const struct phong_exec *ex,
                      void *out, struct phong_render_info *info);

/* How many threads phong_render_exec would render s on, as ex allows (NULL:
 * one): 1 for a render too small for a split to pay for waking a lent
 * pool's workers or, without one, for starting threads of its own. A caller
 * that would have to start a pool for one render asks this first. */
unsigned phong_render_threads(const struct phong_scene *s, const struct phong_exec *ex);

/* A render in pieces, for a caller that encodes rows as they are made
 * instead of holding the whole image: phong_render_exec for the rows
 * [row0, row0 + nrows) of s->image.region only (row0 counted from the
 * region's top row), row r written at out + (r - row0) * stride (stride at
 * least the region's row bytes; the bytes between rows are left alone; out
 * and stride a multiple of 2 at 16 bit, where samples are uint16_t). The
 * rows are those rows of phong_render's image bit for bit, however the
 * region is cut into calls. Pass the path phong_choose_path() gave (AUTO
 * decides again on every call, with the same answer). Returns as
 * phong_render_exec does, or -1 for rows outside the region, a short stride
 * or a misaligned one (nothing written). */
int phong_render_rows(const struct phong_scene *s, enum phong_path path, uint32_t row0,
                      uint32_t nrows, size_t stride, const struct phong_exec *ex, void *out,
                      struct phong_render_info *info);

/* Linear pixels for an HDR file (image.format "exr", contract 1.1): renders
 * the rows [row0, row0 + nrows) of s->image.region (row0 counted from the
 * region's top row, row0 + nrows <= region height) into out, caller-owned:
 * nrows * w * ch doubles, w the region's width, ch 3 (R, G, B) or 4 with
 * alpha (R, G, B, A), rows top to bottom, pixels left to right. A pixel is
 * the mean of its k x k samples' I, unclamped and unencoded (a sample that
 * misses counts as the background, unclamped); with alpha, A = hits / k^2
 * and R, G, B are premultiplied: the hitting samples' I summed over k^2 (a
 * miss counts 0), so a pixel no sample hits is 0, 0, 0, 0. Values are >= 0,
 * never NaN, +inf where I overflows the double range. image.bit_depth and
 * image.encoding are not looked at. The DOUBLE path's arithmetic (its
 * scalar per-sample trace); a region's pixels equal the full image's, and
 * the bytes do not depend on nthreads or on how the rows are split into
 * calls. Uses up to nthreads threads as phong_render does; no allocation.
 * Returns 0, or -1 if a worker thread could not be started (out is then
 * unspecified). info (may be NULL) gets PHONG_PATH_DOUBLE and the pixels
 * traced. */
int phong_render_linear(const struct phong_scene *s, uint32_t row0, uint32_t nrows, unsigned nthreads,
                        double *out, struct phong_render_info *info);

/* phong_render_linear, run as ex says (NULL: on the calling thread alone),
 * as phong_render_exec runs phong_render; the same values whatever the
 * split. Returns -1 only if a thread of its own could not be started. */
int phong_render_linear_exec(const struct phong_scene *s, uint32_t row0, uint32_t nrows,
                             const struct phong_exec *ex, double *out, struct phong_render_info *info);

/* phong_render(), stopping early when *cancel (may be NULL) becomes
 * non-zero: returns 0, -1 (a thread could not start), or PHONG_CANCELLED
 * (out unspecified; every thread has stopped when it returns). */
int phong_render_cancellable(const struct phong_scene *s, enum phong_path path, unsigned nthreads,
                             void *out, struct phong_render_info *info, const atomic_int *cancel);

/* The contract's output transfer: sRGB (IEC 61966-2-1: 12.92 v up to
 * 0.0031308, else 1.055 v^(1/2.4) - 0.055) of a linear value, clamped to
 * [0, 1] first; and round(v * (2^bits - 1)) of the exact product of the
 * double v (clamped to [0, 1]), half up, bits 8 or 16: 0.3 gives 76 in 8 bit
 * although the double 0.3 * 255 is 76.5. */
double phong_srgb_encode(double linear);
uint32_t phong_quantize(double v, unsigned bits);

#endif
