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
 *   phong_shade_points(&s, pts, n, rgb, NULL, NULL);
 *   // an image (or the region s.image.region of it):
 *   void *px = malloc(phong_image_bytes(&s));
 *   struct phong_render_info info;
 *   phong_render(&s, PHONG_PATH_AUTO, px, &info);
 *   // rows 0..15 of it as linear doubles, stopping when *flag is set:
 *   struct phong_rows rows = {PHONG_OUTPUT_LINEAR, PHONG_PATH_AUTO, 0, 16, 0, &flag};
 *   phong_render_rows(&s, &rows, lin, &info);
 *
 * Three entry points: phong_shade_points, phong_render_rows and
 * phong_render (the last a convenience of the second); the rest are
 * questions about a scene. Each works on the calling thread only.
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
    uint32_t bit_depth;      /* 8 or 16 (codes); "exr" also 32 (linear output ignores it) */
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

/* What a call of the core answers. */
enum phong_result {
    PHONG_OK = 0,
    PHONG_CANCELLED = 1, /* the caller's flag was set: the output is unspecified (never
                            to be sent); the call has stopped when it returns */
    PHONG_BAD_ROWS = 2   /* phong_render_rows: rows outside the region, or a stride short
                            of a row or misaligned for the samples (nothing written) */
};

/* The revision of phong_shade_points' numbers, for caches and ETags: "2"
 * since every number is the exact value rounded once (1.2.0); "1" was the
 * long double path within the contract's bound. */
#define PHONG_POINTS_REVISION "2"

/* CANCELLATION. Every entry point below takes a flag the caller owns and may
 * set from any thread (a deadline, a client gone), or NULL. The core only
 * reads it: between points, rows and chunks of a row, each chunk small enough
 * (a fixed number of samples x lights) that a set flag is seen within well
 * under 10 ms on every path, output and image size. With the flag NULL, or
 * never set, the answer is the same bytes, the same bits.
 *
 * THREADS. The core starts none and knows of none: each call works on its
 * caller's thread, on the range it is given, and nothing it writes depends on
 * how a caller cuts an image into row ranges or a point set into point
 * ranges. Splitting over threads is the caller's (src/output/pipeline.c over
 * util/pool.c), as in pbrt-v4's ParallelFor over kernels that know nothing
 * of threads. No allocation anywhere, but MPFR's numbers in the rare last
 * try of the correctly rounded points (src/core/phong_exact.c). */

/* Intensities at the n points (a range of the caller's; any cut of a set
 * into ranges gives the same bits): rgb[i] = min(1, max(0, I)) at
 * P = C + r norm(p[i] - C), seen from the camera as the contract defines
 * (two-sided, local or infinite viewer; for the inside/outside rule O is E,
 * or for an orthographic camera the foot of P on the eye's plane). Evaluated
 * in long double (64-bit significand on x86-64) with the stable forms,
 * rounded to double, so that the rounding of the result itself dominates the
 * error (tested against the MPFR reference; the figures are
 * bench/RESULTS.md's). No point may equal the centre (scene.c rejects it).
 * terms and any of its members may be NULL. An eye exactly at the point
 * (E = P, local viewer: no direction to it) gives no specular term there for
 * any light (contract 1.1). Never NaN or inf (a term beyond the double range
 * is DBL_MAX, its rgb channel 1). Returns PHONG_OK, or PHONG_CANCELLED when
 * *cancel was set (rgb and terms then unspecified). */
enum phong_result phong_shade_points(const struct phong_scene *s, const double (*points)[3], size_t n,
                                     double (*rgb)[3], const struct phong_terms *terms,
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

/* What a render writes for each pixel. */
enum phong_output {
    /* image.bit_depth (8 or 16) codes: uint8_t, or uint16_t in host byte
     * order; R, G, B (, A); each channel clamped to [0, 1], sRGB-encoded when
     * image.encoding asks, quantised as round(value * (2^bits - 1)) of the
     * exact product, half up. A pixel is the mean of its k x k clamped
     * samples (a missing sample counts as the clamped background); with
     * alpha, alpha = hits / k^2 and the colour is the mean of the hitting
     * samples only (the background, alpha 0, when none hits). */
    PHONG_OUTPUT_CODES,
    /* doubles for an HDR file (image.format "exr", contract 1.1): R, G, B
     * (, A), unclamped and unencoded (image.bit_depth and image.encoding are
     * not looked at). A pixel is the mean of its k x k samples' I (a miss
     * counts as the background, unclamped); with alpha, A = hits / k^2 and
     * R, G, B are premultiplied: the hitting samples' I summed over k^2, so
     * a pixel no sample hits is 0, 0, 0, 0. Values are >= 0, never NaN, +inf
     * where I overflows the double range. Always the DOUBLE path's
     * arithmetic: the same trace as the codes' before their clamp. */
    PHONG_OUTPUT_LINEAR
};

/* Bytes of one row of the region in this output: w * channels (3, or 4 with
 * alpha) * (bit_depth / 8 for codes, 8 for linear); phong_image_bytes is
 * that times the region's height (codes). The caller checks the pixel limit
 * before calling. */
size_t phong_row_bytes(const struct phong_scene *s, enum phong_output output);
size_t phong_image_bytes(const struct phong_scene *s);

/* The work of nrows rows of the region, in samples x non-ambient lights
 * (at least one light counted): what a caller compares with what waking
 * another thread costs before it splits a render. */
uint64_t phong_render_work(const struct phong_scene *s, uint32_t nrows);

struct phong_render_info {
    enum phong_path path;    /* the path actually used */
    uint64_t pixels_shaded;  /* pixels whose rays were traced (the rest were background fill) */
};

/* A range of rows to render, and how. */
struct phong_rows {
    enum phong_output output;
    enum phong_path path;     /* codes: AUTO (phong_choose_path, decided again on every call,
                                 with the same answer: a caller cutting an image into many
                                 calls passes the path it chose once), DOUBLE or FLOAT (a scene
                                 outside the float range renders with DOUBLE; info says which).
                                 Linear output ignores it: DOUBLE */
    uint32_t row0, nrows;     /* the region's rows [row0, row0 + nrows), row0 counted from the
                                 region's top row */
    size_t stride;            /* bytes from one output row to the next (0: phong_row_bytes);
                                 the bytes between rows are left alone */
    const atomic_int *cancel; /* NULL, or the caller's flag (CANCELLATION) */
};

/* Renders the rows r of s->image.region that rows asks for, row r at out +
 * (r - row0) * stride, pixels left to right, on the calling thread. A
 * region's pixels equal the same pixels of the full image bit for bit, and
 * rows equal phong_render's rows however the region is cut into calls.
 * Pixels outside the sphere's conservative per-row span are a background
 * fill. out and stride must be multiples of the sample size (2 for 16-bit
 * codes, 8 for linear). info (may be NULL) gets the path and the pixels
 * traced. Both paths and both outputs are tested against the MPFR reference
 * (tests/unit/test_phong.c, test_exr.c). Returns PHONG_OK, PHONG_CANCELLED
 * or PHONG_BAD_ROWS. */
enum phong_result phong_render_rows(const struct phong_scene *s, const struct phong_rows *rows,
                                    void *out, struct phong_render_info *info);

/* phong_render_rows of the whole region in codes (phong_image_bytes(s) at
 * out, rows packed), by path, without a flag: the image as the contract
 * defines it, for tests and tools. Returns PHONG_OK. */
enum phong_result phong_render(const struct phong_scene *s, enum phong_path path, void *out,
                               struct phong_render_info *info);

/* The contract's output transfer: sRGB (IEC 61966-2-1: 12.92 v up to
 * 0.0031308, else 1.055 v^(1/2.4) - 0.055) of a linear value, clamped to
 * [0, 1] first; and round(v * (2^bits - 1)) of the exact product of the
 * double v (clamped to [0, 1]), half up, bits 8 or 16: 0.3 gives 76 in 8 bit
 * although the double 0.3 * 255 is 76.5. */
double phong_srgb_encode(double linear);
uint32_t phong_quantize(double v, unsigned bits);

#endif
