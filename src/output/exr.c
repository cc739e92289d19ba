/* exr.c -- OpenEXR through OpenEXRCore, into memory (see exr.h).
 *
 * OpenEXRCore writes through a pwrite-like callback (exr_write_func_ptr_t):
 * the header in order, the chunks, and at exr_finish the chunk offset table
 * back at its place after the header. The callback keeps a growable buffer
 * and writes each piece at its offset. Each chunk's rows are asked of the
 * row source into a chunk-sized band and encoded by the library's own
 * pipeline (exr_encoding_*: pack the channels, ZIP-compress), reading the
 * interleaved pixels through per-channel strides, on the pool's lanes; the
 * compressed chunks are then written in order on the calling thread.
 *
 * The library is loaded on the first EXR (dlopen of the soname the build
 * found, EXR_SONAME), not at start-up: `phong`, which starts once per image,
 * would otherwise map it, and the zlib it needs, for every PNG too. Its
 * functions are called through the table `lib`, filled once.
 */
#include "output/exr.h"

#include <dlfcn.h>
#include <math.h>
#include <openexr.h>
#include <pthread.h>
#include <stdatomic.h>
#include <string.h>

#include "util/alloc.h"
#include "util/pool.h"

/* ---- half from double ---- */

/* The binary16 pattern nearest v, without a branch (a select per case), so
 * that exrout_pack's loop runs without mispredictions at the sphere's edge
 * (a background of 0 beside the surface's values) and can vectorise:
 * - normal (2^-14 <= |v| < 65520): the double's 52 fraction bits cut to the
 *   half's 10, rounded to nearest even on the 42 dropped; a carry out of the
 *   fraction is the next binade's exponent, as the encoding is ordered;
 * - subnormal or 0 (|v| < 2^-14): a multiple of 2^-24, |v| 2^24 (exact)
 *   rounded to an integer by adding and subtracting 2^52, which rounds to
 *   nearest even in the default rounding mode (the contraction of the two
 *   is not allowed under -std=c11); 1024, the smallest normal, comes out as
 *   its own bits 0x0400;
 * - 65520 and above (the midpoint past 65504, which rounds to even) is
 *   infinity; a NaN the quiet NaN 0x7e00. */
static inline uint16_t half_of(double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    uint32_t sign = (uint32_t)(u >> 48) & 0x8000;
    uint64_t mag = u & ~(UINT64_C(1) << 63); /* the bits of |v|, ordered as the values */
    uint32_t e = (uint32_t)(mag >> 52) - 1023 + 15;
    uint64_t frac = mag & ((UINT64_C(1) << 52) - 1);
    uint32_t h = e << 10 | (uint32_t)(frac >> 42);
    uint64_t rest = frac & ((UINT64_C(1) << 42) - 1), half = UINT64_C(1) << 41;
    h += (uint32_t)(rest > half) | ((uint32_t)(rest == half) & h & 1);
    uint64_t tiny = mag < UINT64_C(0x3f10000000000000); /* |v| < 2^-14 */
    uint64_t as_bits = mag & (0 - tiny);                 /* |v| there, else 0 */
    double as;
    memcpy(&as, &as_bits, sizeof as);
    uint32_t sub = (uint32_t)((as * 0x1p24 + 0x1p52) - 0x1p52);
    uint32_t r = tiny ? sub : h;
    r = mag >= UINT64_C(0x40effe0000000000) ? 0x7c00 : r; /* |v| >= 65520, inf */
    r |= sign;
    return (uint16_t)(mag > UINT64_C(0x7ff0000000000000) ? 0x7e00 : r);
}

uint16_t exrout_half(double v)
{
    return half_of(v);
}

/* The half loop, compiled for AVX-512, AVX2 and baseline x86-64 (the same
 * integer and comparison operations, so the same bits, on each): a select
 * per case vectorises where a branch per value would not. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
static void pack_half(const double *v, size_t n, uint16_t *h)
{
    for (size_t i = 0; i < n; i++) h[i] = half_of(v[i]);
}

void exrout_pack(const double *v, size_t n, unsigned bits, void *dst)
{
    if (bits == 16) {
        pack_half(v, n, dst);
    } else {
        float *f = dst;
        for (size_t i = 0; i < n; i++) f[i] = (float)v[i];
    }
}

/* ---- the library, loaded on first use ---- */

#define EXR_FUNCTIONS(X) \
    X(exr_add_channel) \
    X(exr_add_part) \
    X(exr_encoding_choose_default_routines) \
    X(exr_encoding_destroy) \
    X(exr_encoding_initialize) \
    X(exr_encoding_run) \
    X(exr_encoding_update) \
    X(exr_finish) \
    X(exr_get_scanlines_per_chunk) \
    X(exr_initialize_required_attr) \
    X(exr_set_zip_compression_level) \
    X(exr_start_write) \
    X(exr_write_header) \
    X(exr_write_scanline_chunk) \
    X(exr_write_scanline_chunk_info)

static struct {
#define EXR_FIELD(name) __typeof__(name) *name;
    EXR_FUNCTIONS(EXR_FIELD)
#undef EXR_FIELD
} lib;
static pthread_once_t lib_once = PTHREAD_ONCE_INIT;
static int lib_ok;

static void lib_load(void)
{
    void *h = dlopen(EXR_SONAME, RTLD_NOW | RTLD_LOCAL);
    if (!h) return;
    int ok = 1;
    /* dlsym's object pointer to a function pointer, as POSIX requires */
#define EXR_LOAD(name)                                                                             \
    {                                                                                              \
        void *f = dlsym(h, #name);                                                                 \
        if (f) memcpy(&lib.name, &f, sizeof f);                                                    \
        else ok = 0;                                                                               \
    }
    EXR_FUNCTIONS(EXR_LOAD)
#undef EXR_LOAD
    lib_ok = ok; /* the handle stays open for the process's life */
}

bool exrout_available(void)
{
    pthread_once(&lib_once, lib_load);
    return lib_ok;
}

/* ---- the file in memory ---- */

struct sink {
    char *data;
    size_t len, cap;
    int oom;
};

/* pwrite into the buffer: the pieces may come out of order (the offset
 * table last); a gap, if ever, is zeros */
static int64_t sink_write(exr_const_context_t ctxt, void *userdata, const void *buffer, uint64_t sz,
                          uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    struct sink *s = userdata;
    if (offset > SIZE_MAX / 2 || sz > SIZE_MAX / 2) {
        s->oom = 1;
        if (error_cb) error_cb(ctxt, EXR_ERR_WRITE_IO, "write beyond the address space");
        return -1;
    }
    size_t end = (size_t)offset + (size_t)sz;
    if (end > s->cap) {
        size_t cap = s->cap ? s->cap : 65536;
        while (cap < end) cap *= 2;
        char *p = mem_realloc(s->data, cap);
        if (!p) {
            s->oom = 1;
            if (error_cb) error_cb(ctxt, EXR_ERR_OUT_OF_MEMORY, "out of memory");
            return -1;
        }
        s->data = p;
        s->cap = cap;
    }
    if (offset > s->len) memset(s->data + s->len, 0, (size_t)offset - s->len);
    memcpy(s->data + offset, buffer, (size_t)sz);
    if (end > s->len) s->len = end;
    return (int64_t)sz;
}

/* OpenEXRCore reports every failure through the return codes too */
static void quiet(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    (void)ctxt;
    (void)code;
    (void)msg;
}

static int channel_index(const char *name)
{
    switch (name[0]) {
    case 'R': return 0;
    case 'G': return 1;
    case 'B': return 2;
    default: return 3;
    }
}

/* One chunk: where it goes (exr_write_scanline_chunk_info), then its
 * compressed bytes (a copy of the library pipeline's), mem_alloc'd. */
struct chunk {
    exr_chunk_info_t ci;
    void *data;
    uint64_t len;
};

/* The chunks' compression, shared by the lanes: each lane takes the next
 * chunk not yet taken until none is left or one has failed. */
struct compress {
    exr_const_context_t ctxt;
    int part;
    const struct exrout_image *im;
    const struct exrout_rows *src;
    uint32_t lines, nchunks;
    struct chunk *chunks;
    atomic_uint next;  /* the next chunk to take */
    atomic_int failed; /* a lane failed: the others stop */
    int rc;            /* the first failure: a fill's value, or EXROUT_NO_MEMORY (under failed) */
};

static void compress_fail(struct compress *cp, int rc)
{
    int expected = 0;
    if (atomic_compare_exchange_strong(&cp->failed, &expected, 1)) cp->rc = rc;
}

/* Encodes one chunk (rows made by src into px, then the library's pack and
 * ZIP) with the lane's library pipeline, whose write and wait-for-my-turn
 * step are switched off so that lanes may run at once; the caller writes
 * the chunks in order. Returns 0, a fill's value or EXROUT_NO_MEMORY. */
static int compress_one(struct compress *cp, uint32_t c, unsigned char *px, void *scratch,
                        exr_encode_pipeline_t *pipe, int *piped)
{
    const struct exrout_image *im = cp->im;
    size_t bpe = im->bits / 8, ch = im->alpha ? 4 : 3, pxbytes = ch * bpe;
    size_t rowbytes = (size_t)im->width * pxbytes;
    uint16_t pt = im->bits == 16 ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT;
    uint32_t y = c * cp->lines, n = im->height - y < cp->lines ? im->height - y : cp->lines;
    int f = cp->src->fill(cp->src->ctx, y, n, px, rowbytes, scratch);
    if (f) return f;
    struct chunk *ck = &cp->chunks[c];
    exr_result_t r = *piped ? lib.exr_encoding_update(cp->ctxt, cp->part, &ck->ci, pipe)
                            : lib.exr_encoding_initialize(cp->ctxt, cp->part, &ck->ci, pipe);
    if (r != EXR_ERR_SUCCESS) return EXROUT_NO_MEMORY;
    *piped = 1;
    for (int k = 0; k < pipe->channel_count; k++) {
        exr_coding_channel_info_t *cc = &pipe->channels[k];
        cc->encode_from_ptr = px + (size_t)channel_index(cc->channel_name) * bpe;
        cc->user_pixel_stride = (int32_t)pxbytes;
        cc->user_line_stride = (int32_t)rowbytes;
        cc->user_data_type = pt;
        cc->user_bytes_per_element = (int16_t)bpe;
    }
    r = lib.exr_encoding_choose_default_routines(cp->ctxt, cp->part, pipe);
    if (r != EXR_ERR_SUCCESS) return EXROUT_NO_MEMORY;
    pipe->yield_until_ready_fn = NULL;
    pipe->write_fn = NULL;
    r = lib.exr_encoding_run(cp->ctxt, cp->part, pipe);
    if (r != EXR_ERR_SUCCESS || !pipe->compressed_buffer || pipe->compressed_bytes == 0)
        return EXROUT_NO_MEMORY;
    ck->data = mem_alloc(pipe->compressed_bytes);
    if (!ck->data) return EXROUT_NO_MEMORY;
    memcpy(ck->data, pipe->compressed_buffer, pipe->compressed_bytes);
    ck->len = pipe->compressed_bytes;
    return 0;
}

/* A task of the pool: one lane, with its own library pipeline and a band of
 * one chunk's pixels. */
static void compress_lane(void *arg, unsigned lane)
{
    (void)lane;
    struct compress *cp = arg;
    const struct exrout_image *im = cp->im;
    size_t rowbytes = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bits / 8);
    unsigned char *px = NULL;
    void *scratch = NULL;
    size_t sb = cp->src->scratch_bytes;
    exr_encode_pipeline_t pipe = EXR_ENCODE_PIPELINE_INITIALIZER;
    int piped = 0;
    for (;;) {
        if (atomic_load_explicit(&cp->failed, memory_order_relaxed)) break;
        uint32_t c = atomic_fetch_add_explicit(&cp->next, 1, memory_order_relaxed);
        if (c >= cp->nchunks) break;
        if ((!px && !(px = mem_alloc(rowbytes * cp->lines))) ||
            (sb && !scratch && !(scratch = mem_alloc(sb * cp->lines)))) {
            compress_fail(cp, EXROUT_NO_MEMORY);
            break;
        }
        int rc = compress_one(cp, c, px, scratch, &pipe, &piped);
        if (rc) {
            compress_fail(cp, rc);
            break;
        }
    }
    if (piped && lib.exr_encoding_destroy(cp->ctxt, &pipe) != EXR_ERR_SUCCESS)
        compress_fail(cp, EXROUT_NO_MEMORY);
    mem_free(px);
    mem_free(scratch);
}

/* Every chunk compressed, by up to im->threads lanes of im->pool (the
 * calling thread's included). Returns 0 or the first failure. */
static int compress_chunks(exr_const_context_t ctxt, int part, const struct exrout_image *im,
                           const struct exrout_rows *src, uint32_t lines, struct chunk *chunks,
                           uint32_t nchunks)
{
    struct compress cp = {ctxt, part, im, src, lines, nchunks, chunks, 0, 0, 0};
    atomic_init(&cp.next, 0);
    atomic_init(&cp.failed, 0);
    unsigned lanes = im->threads < 1 ? 1 : im->threads;
    if (lanes > nchunks) lanes = nchunks;
    pool_for(im->pool, lanes, lanes, compress_lane, &cp);
    return atomic_load(&cp.failed) ? cp.rc : 0;
}

/* exrout_encode's row source: the rows copied from the pixels. */
struct copy_src {
    const struct exrout_image *im;
    const void *pixels;
};

static int copy_rows(void *ctx, uint32_t y, uint32_t n, void *dst, size_t stride, void *scratch)
{
    (void)scratch;
    const struct copy_src *cs = ctx;
    const struct exrout_image *im = cs->im;
    size_t row = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bits / 8);
    const unsigned char *px = (const unsigned char *)cs->pixels + row * y;
    for (uint32_t k = 0; k < n; k++) memcpy((unsigned char *)dst + stride * k, px + row * k, row);
    return 0;
}

int exrout_encode(const struct exrout_image *im, const void *pixels, char **exr, size_t *len)
{
    *exr = NULL;
    *len = 0;
    if (!pixels) return EXROUT_NO_MEMORY;
    struct copy_src cs = {im, pixels};
    struct exrout_rows src = {copy_rows, &cs, 0};
    return exrout_encode_rows(im, &src, exr, len);
}

/* The file's one part and its header: the windows, ZIP at zlib level 1,
 * the channels. */
static exr_result_t write_header(exr_context_t ctxt, const struct exrout_image *im, int *part)
{
    exr_result_t r = lib.exr_add_part(ctxt, NULL, EXR_STORAGE_SCANLINE, part);
    if (r != EXR_ERR_SUCCESS) return r;
    exr_attr_box2i_t disp, data;
    memset(&disp, 0, sizeof disp);
    memset(&data, 0, sizeof data);
    disp.max.x = (int32_t)im->full_width - 1;
    disp.max.y = (int32_t)im->full_height - 1;
    data.min.x = (int32_t)im->x0;
    data.min.y = (int32_t)im->y0;
    data.max.x = (int32_t)(im->x0 + im->width - 1);
    data.max.y = (int32_t)(im->y0 + im->height - 1);
    exr_attr_v2f_t swc;
    memset(&swc, 0, sizeof swc);
    r = lib.exr_initialize_required_attr(ctxt, *part, &disp, &data, 1.f, &swc, 1.f,
                                         EXR_LINEORDER_INCREASING_Y, EXR_COMPRESSION_ZIP);
    /* zlib level 1, as the PNG's deflate is ISA-L's level 1: latency
     * before size (the library's default level is slower for smaller
     * files; api/CHOICES.md 41) */
    if (r == EXR_ERR_SUCCESS) r = lib.exr_set_zip_compression_level(ctxt, *part, 1);
    static const char *const names[4] = {"R", "G", "B", "A"};
    unsigned ch = im->alpha ? 4 : 3;
    for (unsigned c = 0; c < ch && r == EXR_ERR_SUCCESS; c++)
        r = lib.exr_add_channel(ctxt, *part, names[c], im->bits == 16 ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT,
                                EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (r == EXR_ERR_SUCCESS) r = lib.exr_write_header(ctxt);
    return r;
}

int exrout_encode_rows(const struct exrout_image *im, const struct exrout_rows *src, char **exr,
                       size_t *len)
{
    *exr = NULL;
    *len = 0;
    if (!im || !src || !src->fill || im->width < 1 || im->height < 1 ||
        (im->bits != 16 && im->bits != 32) || im->x0 > INT32_MAX - im->width ||
        im->y0 > INT32_MAX - im->height)
        return EXROUT_NO_MEMORY;
    if (!exrout_available()) return EXROUT_NO_LIBRARY;
    struct sink sk = {NULL, 0, 0, 0};
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = quiet;
    init.alloc_fn = mem_alloc;
    init.free_fn = mem_free;
    init.user_data = &sk;
    init.write_fn = sink_write;
    exr_context_t ctxt = NULL;
    int part = 0;
    exr_result_t r = lib.exr_start_write(&ctxt, "phongd.exr", EXR_WRITE_FILE_DIRECTLY, &init);
    if (r == EXR_ERR_SUCCESS) r = write_header(ctxt, im, &part);
    int32_t lines = 16; /* ZIP's scanlines per chunk */
    if (r == EXR_ERR_SUCCESS) r = lib.exr_get_scanlines_per_chunk(ctxt, part, &lines);
    if (r == EXR_ERR_SUCCESS && lines < 1) r = EXR_ERR_INVALID_ARGUMENT;
    uint32_t nchunks = r == EXR_ERR_SUCCESS ? (im->height + (uint32_t)lines - 1) / (uint32_t)lines : 0;
    struct chunk *chunks = nchunks ? mem_calloc(nchunks, sizeof *chunks) : NULL;
    if (nchunks && !chunks) {
        r = EXR_ERR_OUT_OF_MEMORY;
        nchunks = 0;
    }
    /* every chunk's place, on this thread (the library's write bookkeeping) */
    for (uint32_t c = 0; c < nchunks && r == EXR_ERR_SUCCESS; c++)
        r = lib.exr_write_scanline_chunk_info(ctxt, part, (int)(im->y0 + c * (uint32_t)lines), &chunks[c].ci);
    int fill_rc = 0;
    if (r == EXR_ERR_SUCCESS && nchunks) {
        fill_rc = compress_chunks(ctxt, part, im, src, (uint32_t)lines, chunks, nchunks);
        if (fill_rc) r = EXR_ERR_UNKNOWN;
    }
    /* and written in order: the same bytes whichever thread compressed what */
    for (uint32_t c = 0; c < nchunks && r == EXR_ERR_SUCCESS; c++)
        r = lib.exr_write_scanline_chunk(ctxt, part, (int)(im->y0 + c * (uint32_t)lines), chunks[c].data,
                                     chunks[c].len);
    for (uint32_t c = 0; c < nchunks; c++) mem_free(chunks[c].data);
    mem_free(chunks);
    if (ctxt) {
        /* exr_finish writes the offset table (on success) and frees the context */
        exr_result_t f = lib.exr_finish(&ctxt);
        if (r == EXR_ERR_SUCCESS) r = f;
    }
    if (r != EXR_ERR_SUCCESS || sk.oom) {
        mem_free(sk.data);
        return fill_rc ? fill_rc : EXROUT_NO_MEMORY;
    }
    *exr = sk.data;
    *len = sk.len;
    return 0;
}
