/* phong.c -- the dispatcher: phong_render_rows (the path, the output, each
 * row's span, the cancellation chunks) and phong_choose_path. It starts no
 * thread: a caller splits an image into row ranges (src/output/pipeline.c).
 *
 * A render is split here and computed by the kernels: per row, the pixels
 * outside the sphere's span (phong__row_span) are a background fill and the
 * span goes to one kernel, the FLOAT kernel (phong_float.c) where the path
 * is FLOAT, else the DOUBLE path's batched kernel (phong_dbatch.c) where
 * phong__dbatch_ok, else its scalar loop (phong_scalar.c). The pixels the
 * float kernel cannot certify come back here as a list and are rendered
 * again by the DOUBLE kernel, so the kernels never call each other or this
 * file: they call only the shared shading and colour code (phong_shade.c,
 * phong_colour.c). Every choice made here is about speed; the bytes are the
 * DOUBLE path's whatever is chosen (tested).
 */
#include "phong.h"
#include "core/phong_dispatch.h"
#include "core/phong_float.h"
#include "core/phong_kernels.h"

#include <string.h>

const char *phong_path_name(enum phong_path p)
{
    switch (p) {
    case PHONG_PATH_DOUBLE: return "double";
    case PHONG_PATH_FLOAT: return "float";
    case PHONG_PATH_AUTO: break;
    }
    return "auto";
}

/* Bytes of one sample in this output. */
static size_t sample_bytes(const struct phong_scene *s, enum phong_output output)
{
    return output == PHONG_OUTPUT_LINEAR ? sizeof(double) : s->image.bit_depth / 8;
}

size_t phong_row_bytes(const struct phong_scene *s, enum phong_output output)
{
    size_t ch = s->image.alpha ? 4 : 3;
    return (size_t)s->image.region[2] * ch * sample_bytes(s, output);
}

size_t phong_image_bytes(const struct phong_scene *s)
{
    return phong_row_bytes(s, PHONG_OUTPUT_CODES) * s->image.region[3];
}

uint64_t phong_render_work(const struct phong_scene *s, uint32_t nrows)
{
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    const struct phong_image *im = &s->image;
    uint64_t lights = x.nfast > 1 ? (uint64_t)x.nfast : 1;
    return (uint64_t)im->region[2] * nrows * im->samples * im->samples * lights;
}

/* The cheapest path that holds the bound: FLOAT wherever the float kernel
 * accepts the scene (phong__fctx_init decides from its conditioning). */
enum phong_path phong_choose_path(const struct phong_scene *s)
{
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    struct phong__fctx f;
    return phong__fctx_init(&x, &f) ? PHONG_PATH_FLOAT : PHONG_PATH_DOUBLE;
}

/* The background pixels [c0, c1) of a row: one pixel written, then copied
 * in doubling blocks (memcpy speed). */
static void fill_bg(const struct phong__out *o, void *row, uint32_t c0, uint32_t c1)
{
    if (c0 >= c1) return;
    phong__put_background(o, row, c0);
    size_t px = phong__pixel_bytes(o);
    char *p = (char *)row + (size_t)c0 * px;
    size_t have = px, total = (size_t)(c1 - c0) * px;
    while (have < total) {
        size_t n = have < total - have ? have : total - have;
        memcpy(p + have, p, n);
        have += n;
    }
}

/* One call's rows: the scene's constants and the choices made for them. */
struct job {
    const struct phong__ctx *x;
    const struct phong__out *o;
    bool use_float;  /* rows by the FLOAT kernel (fctx), its fallbacks by a DOUBLE one */
    bool use_dbatch; /* DOUBLE pixels by the batched kernel, else by the scalar loop */
    const struct phong__fctx *fctx;
    const atomic_int *cancel; /* NULL, or looked at before every row and chunk */
    uint32_t chunk;           /* columns per chunk of a span (UINT32_MAX without a flag) */
    uint64_t shaded;
};

static bool cancelled(const struct job *jb)
{
    return jb->cancel && atomic_load_explicit(jb->cancel, memory_order_relaxed);
}

/* The DOUBLE path's pixels c0 .. c1 - 1 of row j, by the job's DOUBLE kernel. */
static uint64_t double_row(const struct job *jb, uint32_t j, uint32_t c0, uint32_t c1, void *row)
{
    if (jb->use_dbatch) return phong__render_row_dbatch(jb->x, jb->o, j, c0, c1, row);
    return phong__render_row_scalar(jb->x, jb->o, j, c0, c1, row);
}

/* The FLOAT path's pixels c0 .. c1 - 1 of row j: the float kernel renders
 * them and lists those it cannot certify, which the DOUBLE kernel then
 * renders again (gathered into batches: a lane each; the same bytes as the
 * scalar loop, which renders them where the batch does not). */
static uint64_t float_row(const struct job *jb, uint32_t j, uint32_t c0, uint32_t c1, void *row)
{
    struct phong__fallback fb;
    for (uint32_t c = c0; c < c1;) {
        fb.n = 0;
        c = phong__render_row_float(jb->fctx, jb->x, jb->o, j, c, c1, row, &fb);
        if (jb->use_dbatch) {
            phong__render_cols_dbatch(jb->x, jb->o, j, fb.col, fb.n, row);
        } else {
            for (uint32_t m = 0; m < fb.n; m++)
                phong__render_row_scalar(jb->x, jb->o, j, fb.col[m], fb.col[m] + 1, row);
        }
    }
    return c1 - c0;
}

/* Image row j into row: the background outside the span, the span by the
 * kernel in chunks, the flag looked at between them. Returns false when the
 * flag was seen set. */
static bool render_row(struct job *jb, uint32_t j, void *row)
{
    const struct phong_image *im = &jb->x->s->image;
    uint32_t rx = im->region[0], rw = im->region[2];
    uint32_t i0, i1;
    phong__row_span(jb->x, j, &i0, &i1);
    if (i0 < rx) i0 = rx;
    if (i1 > rx + rw) i1 = rx + rw;
    if (i0 >= i1) {
        fill_bg(jb->o, row, 0, rw);
        return true;
    }
    fill_bg(jb->o, row, 0, i0 - rx);
    fill_bg(jb->o, row, i1 - rx, rw);
    /* under a flag, the span in chunks, so that a set flag is seen soon */
    for (uint32_t c0 = i0; c0 < i1;) {
        uint32_t c1 = i1 - c0 > jb->chunk ? c0 + jb->chunk : i1;
        if (c0 > i0 && cancelled(jb)) return false;
        if (jb->use_float) jb->shaded += float_row(jb, j, c0, c1, row);
        else jb->shaded += double_row(jb, j, c0, c1, row);
        c0 = c1;
    }
    return true;
}

/* Columns per chunk of a span under a flag: about chunk_work samples x (1 +
 * lights), a multiple of 8 (whole batches of the float kernel from 2 x 2
 * samples up, 8 lanes of the double one); UINT32_MAX without a flag. */
static uint32_t chunk_columns(const struct phong__ctx *x, const atomic_int *cancel, unsigned chunk_work)
{
    if (!cancel) return UINT32_MAX;
    const struct phong_image *im = &x->s->image;
    uint64_t per = (uint64_t)im->samples * im->samples * (1u + (unsigned)x->n_active);
    uint64_t c = (chunk_work ? chunk_work : PHONG__CANCEL_CHUNK_WORK) / per;
    return c < 8 ? 8 : c > UINT32_MAX ? UINT32_MAX / 8 * 8 : (uint32_t)(c / 8 * 8);
}

enum phong_result phong__render_rows_with(const struct phong_scene *s, const struct phong_rows *rows,
                                          void *out, struct phong_render_info *info,
                                          const struct phong__render_opts *opts)
{
    static const struct phong__render_opts none;
    if (!opts) opts = &none;
    const struct phong_image *im = &s->image;
    enum phong_output output = rows->output;
    size_t stride = rows->stride ? rows->stride : phong_row_bytes(s, output);
    size_t sample = sample_bytes(s, output);
    uint32_t rh = im->region[3];
    if (rows->row0 > rh || rows->nrows > rh - rows->row0 || stride < phong_row_bytes(s, output) ||
        stride % sample || (uintptr_t)out % sample)
        return PHONG_BAD_ROWS;
    struct phong__ctx x;
    phong__ctx_init(s, &x);
    phong__span_init(&x);
    if (opts->no_cull) x.cull = false;
    struct phong__out o;
    phong__out_init(s, output, &o);
    /* linear output is the DOUBLE path's: the float kernel writes codes */
    enum phong_path path = output == PHONG_OUTPUT_LINEAR ? PHONG_PATH_DOUBLE : rows->path;
    if (path == PHONG_PATH_AUTO) path = phong_choose_path(s);
    struct phong__fctx fx;
    bool use_float = path == PHONG_PATH_FLOAT && phong__fctx_init(&x, &fx);
    if (!use_float) path = PHONG_PATH_DOUBLE;
    /* the DOUBLE path (rows, or the float kernel's fallbacks) in batches
     * wherever that is faster (the same bytes) */
    bool use_dbatch = !opts->scalar_double && phong__dbatch_ok(&x);
    struct job jb = {&x, &o, use_float, use_dbatch, &fx, rows->cancel,
                     chunk_columns(&x, rows->cancel, opts->chunk_work), 0};
    enum phong_result rc = PHONG_OK;
    for (uint32_t r = 0; r < rows->nrows; r++) {
        if (cancelled(&jb) || !render_row(&jb, im->region[1] + rows->row0 + r, (char *)out + stride * r)) {
            rc = PHONG_CANCELLED;
            break;
        }
    }
    if (info) {
        info->path = path;
        info->pixels_shaded = jb.shaded;
    }
    return rc;
}

enum phong_result phong_render_rows(const struct phong_scene *s, const struct phong_rows *rows,
                                    void *out, struct phong_render_info *info)
{
    return phong__render_rows_with(s, rows, out, info, NULL);
}

enum phong_result phong_render(const struct phong_scene *s, enum phong_path path, void *out,
                               struct phong_render_info *info)
{
    struct phong_rows rows = {PHONG_OUTPUT_CODES, path, 0, s->image.region[3], 0, NULL};
    return phong__render_rows_with(s, &rows, out, info, NULL);
}
