/* exr.c -- OpenEXR through OpenEXRCore, into memory (see exr.h).
 *
 * OpenEXRCore writes through a pwrite-like callback (exr_write_func_ptr_t):
 * the header in order, the chunks, and at exr_finish the chunk offset table
 * back at its place after the header. The callback keeps a growable buffer
 * and writes each piece at its offset. Chunks are encoded one after the
 * other by the library's own pipeline (exr_encoding_*: pack the channels,
 * ZIP-compress), reading the interleaved pixels through per-channel strides.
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
#include <string.h>

#include "util/alloc.h"

/* ---- half from double ---- */

uint16_t exrout_half(double v)
{
    if (isnan(v)) return 0x7e00;
    uint16_t sign = signbit(v) ? 0x8000 : 0;
    double a = fabs(v);
    /* 65504 is the largest half; the midpoint to the next binade (65520)
     * rounds to even, which is infinity */
    if (a >= 65520.0) return sign | 0x7c00;
    if (a < 0x1p-14) {
        /* subnormal (or 0): a multiple of 2^-24; rint rounds to nearest even
         * (the default rounding mode), the scaling by 2^24 is exact; 1024
         * is the smallest normal, whose bits are exactly 0x0400 */
        return sign | (uint16_t)rint(a * 0x1p24);
    }
    int e;
    double m = frexp(a, &e); /* a = m 2^e, m in [0.5, 1) */
    /* 11 significant bits: m 2^11 in [1024, 2048), rounded to an integer */
    double q = rint(ldexp(m, 11));
    if (q == 2048) {
        q = 1024;
        e++;
    }
    /* a = q 2^(e - 11), q in [1024, 2048): biased exponent e - 1 + 15 */
    uint32_t bexp = (uint32_t)(e - 1 + 15);
    if (bexp >= 31) return sign | 0x7c00;
    return sign | (uint16_t)(bexp << 10 | ((uint32_t)q - 1024));
}

void exrout_pack(const double *v, size_t n, unsigned bits, void *dst)
{
    if (bits == 16) {
        uint16_t *h = dst;
        for (size_t i = 0; i < n; i++) h[i] = exrout_half(v[i]);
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
 * compressed bytes (a copy of the pipeline's), mem_alloc'd. */
struct chunk {
    exr_chunk_info_t ci;
    void *data;
    uint64_t len;
};

struct cjob {
    exr_const_context_t ctxt;
    int part;
    const struct exrout_image *im;
    uint32_t lines, nchunks, tid, nthreads;
    struct chunk *chunks;
    exr_result_t r;
};

/* Compresses chunks tid, tid + nthreads, ... with one pipeline: the
 * library's pack and ZIP, with its write and its wait-for-my-turn step
 * switched off, so that threads may run at once; the caller writes them. */
static void *cworker(void *arg)
{
    struct cjob *jb = arg;
    const struct exrout_image *im = jb->im;
    exr_encode_pipeline_t pipe = EXR_ENCODE_PIPELINE_INITIALIZER;
    int piped = 0;
    exr_result_t r = EXR_ERR_SUCCESS;
    size_t bpe = im->bits / 8, ch = im->alpha ? 4 : 3, pxbytes = ch * bpe;
    size_t rowbytes = (size_t)im->width * pxbytes;
    uint16_t pt = im->bits == 16 ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT;
    for (uint32_t c = jb->tid; c < jb->nchunks && r == EXR_ERR_SUCCESS; c += jb->nthreads) {
        struct chunk *ck = &jb->chunks[c];
        r = piped ? lib.exr_encoding_update(jb->ctxt, jb->part, &ck->ci, &pipe)
                  : lib.exr_encoding_initialize(jb->ctxt, jb->part, &ck->ci, &pipe);
        if (r != EXR_ERR_SUCCESS) break;
        piped = 1;
        size_t y = (size_t)c * jb->lines;
        for (int k = 0; k < pipe.channel_count; k++) {
            exr_coding_channel_info_t *cc = &pipe.channels[k];
            cc->encode_from_ptr = (const uint8_t *)im->pixels + y * rowbytes +
                                  (size_t)channel_index(cc->channel_name) * bpe;
            cc->user_pixel_stride = (int32_t)pxbytes;
            cc->user_line_stride = (int32_t)rowbytes;
            cc->user_data_type = pt;
            cc->user_bytes_per_element = (int16_t)bpe;
        }
        r = lib.exr_encoding_choose_default_routines(jb->ctxt, jb->part, &pipe);
        if (r != EXR_ERR_SUCCESS) break;
        pipe.yield_until_ready_fn = NULL;
        pipe.write_fn = NULL;
        r = lib.exr_encoding_run(jb->ctxt, jb->part, &pipe);
        if (r != EXR_ERR_SUCCESS) break;
        if (!pipe.compressed_buffer || pipe.compressed_bytes == 0) {
            r = EXR_ERR_INVALID_ARGUMENT;
            break;
        }
        ck->data = mem_alloc(pipe.compressed_bytes);
        if (!ck->data) {
            r = EXR_ERR_OUT_OF_MEMORY;
            break;
        }
        memcpy(ck->data, pipe.compressed_buffer, pipe.compressed_bytes);
        ck->len = pipe.compressed_bytes;
    }
    if (piped) {
        exr_result_t d = lib.exr_encoding_destroy(jb->ctxt, &pipe);
        if (r == EXR_ERR_SUCCESS) r = d;
    }
    jb->r = r;
    return NULL;
}

#define EXROUT_MAXT 64

static exr_result_t compress_chunks(exr_const_context_t ctxt, int part, const struct exrout_image *im,
                                    uint32_t lines, struct chunk *chunks, uint32_t nchunks)
{
    unsigned T = im->threads < 1 ? 1 : im->threads;
    if (T > EXROUT_MAXT) T = EXROUT_MAXT;
    if (T > nchunks) T = nchunks;
    struct cjob jobs[EXROUT_MAXT];
    pthread_t th[EXROUT_MAXT];
    for (unsigned t = 0; t < T; t++)
        jobs[t] = (struct cjob){ctxt, part, im, lines, nchunks, t, T, chunks, EXR_ERR_SUCCESS};
    unsigned started = 0;
    exr_result_t r = EXR_ERR_SUCCESS;
    for (unsigned t = 1; t < T; t++) {
        if (pthread_create(&th[t], NULL, cworker, &jobs[t]) != 0) break; /* its chunks: below */
        started = t;
    }
    cworker(&jobs[0]);
    for (unsigned t = 1; t <= started; t++) pthread_join(th[t], NULL);
    /* a thread that did not start leaves its chunks to this one */
    for (unsigned t = started + 1; t < T; t++) cworker(&jobs[t]);
    for (unsigned t = 0; t < T; t++)
        if (r == EXR_ERR_SUCCESS) r = jobs[t].r;
    return r;
}

int exrout_encode(const struct exrout_image *im, char **exr, size_t *len)
{
    *exr = NULL;
    *len = 0;
    if (!im || !im->pixels || im->width < 1 || im->height < 1 || (im->bits != 16 && im->bits != 32) ||
        im->x0 > INT32_MAX - im->width || im->y0 > INT32_MAX - im->height)
        return -1;
    if (!exrout_available()) return -2;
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
    if (r == EXR_ERR_SUCCESS) r = lib.exr_add_part(ctxt, NULL, EXR_STORAGE_SCANLINE, &part);
    if (r == EXR_ERR_SUCCESS) {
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
        r = lib.exr_initialize_required_attr(ctxt, part, &disp, &data, 1.f, &swc, 1.f,
                                         EXR_LINEORDER_INCREASING_Y, EXR_COMPRESSION_ZIP);
        /* zlib level 1, as the PNG's deflate is ISA-L's level 1: latency
         * before size (the library's default level is slower for smaller
         * files; api/CHOICES.md 41) */
        if (r == EXR_ERR_SUCCESS) r = lib.exr_set_zip_compression_level(ctxt, part, 1);
    }
    static const char *const names[4] = {"R", "G", "B", "A"};
    unsigned ch = im->alpha ? 4 : 3;
    for (unsigned c = 0; c < ch && r == EXR_ERR_SUCCESS; c++)
        r = lib.exr_add_channel(ctxt, part, names[c], im->bits == 16 ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT,
                            EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (r == EXR_ERR_SUCCESS) r = lib.exr_write_header(ctxt);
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
    if (r == EXR_ERR_SUCCESS && nchunks) r = compress_chunks(ctxt, part, im, (uint32_t)lines, chunks, nchunks);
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
        return -1;
    }
    *exr = sk.data;
    *len = sk.len;
    return 0;
}
