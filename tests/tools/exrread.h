/* exrread.h -- an OpenEXR file in memory read back with OpenEXRCore's own
 * decoder (exr_start_read with a memory read function, exr_decoding_*), into
 * the layout phongd's writer takes: rows, channels R, G, B (, A) interleaved,
 * half bit patterns or floats (the first channel's type, d.bits). For the
 * tests (test_exr.c) and the EXR judge (exrsame.c).
 *
 *   struct exrread d;
 *   if (exrread(file, len, &d) == 0) { ... d.px ...; free(d.px); }
 */
#ifndef PHONGD_TESTS_EXRREAD_H
#define PHONGD_TESTS_EXRREAD_H

#include <openexr.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>


struct src {
    const char *p;
    size_t n;
};

static int64_t src_read(exr_const_context_t ctxt, void *ud, void *buf, uint64_t sz, uint64_t off,
                        exr_stream_error_func_ptr_t err)
{
    (void)ctxt;
    (void)err;
    const struct src *s = ud;
    if (off >= s->n) return 0;
    if (sz > s->n - off) sz = s->n - off;
    memcpy(buf, s->p + off, sz);
    return (int64_t)sz;
}

static int64_t src_size(exr_const_context_t ctxt, void *ud)
{
    (void)ctxt;
    return (int64_t)((const struct src *)ud)->n;
}

static void exrread_quiet(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    (void)ctxt;
    (void)code;
    (void)msg;
}

struct exrread {
    int x0, y0, x1, y1, dx1, dy1; /* data window, display window's max */
    int nch, compression;
    unsigned bits; /* 16 or 32: the first channel's type (every channel is read as that) */
    char names[4];
    int types[4];
    void *px; /* interleaved R, G, B (, A) as written; the caller frees it (free) */
};

/* Reads the whole file with OpenEXRCore's decoder into the writer's layout. */
static int exrread(const char *file, size_t len, struct exrread *d)
{
    memset(d, 0, sizeof *d);
    struct src sr = {file, len};
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.user_data = &sr;
    init.read_fn = src_read;
    init.size_fn = src_size;
    init.error_handler_fn = exrread_quiet;
    exr_context_t c = NULL;
    if (exr_start_read(&c, "memory.exr", &init) != EXR_ERR_SUCCESS) return -1;
    exr_attr_box2i_t dw, disp;
    exr_compression_t comp;
    const exr_attr_chlist_t *cl = NULL;
    int rc = exr_get_data_window(c, 0, &dw) || exr_get_display_window(c, 0, &disp) ||
             exr_get_compression(c, 0, &comp) || exr_get_channels(c, 0, &cl);
    if (rc) {
        exr_finish(&c);
        return -1;
    }
    d->x0 = dw.min.x, d->y0 = dw.min.y, d->x1 = dw.max.x, d->y1 = dw.max.y;
    d->dx1 = disp.max.x, d->dy1 = disp.max.y;
    d->compression = (int)comp;
    d->nch = cl->num_channels;
    for (int k = 0; k < cl->num_channels && k < 4; k++) {
        d->names[k] = cl->entries[k].name.str[0];
        d->types[k] = (int)cl->entries[k].pixel_type;
    }
    d->bits = d->types[0] == EXR_PIXEL_HALF ? 16 : 32; /* (UINT: 32 as well) */
    int w = d->x1 - d->x0 + 1, h = d->y1 - d->y0 + 1, ch = d->nch, bpe = (int)d->bits / 8;
    d->px = calloc((size_t)w * h * ch, (size_t)bpe);
    int32_t lines = 1;
    exr_get_scanlines_per_chunk(c, 0, &lines);
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    int inited = 0;
    exr_result_t r = EXR_ERR_SUCCESS;
    for (int y = d->y0; y <= d->y1 && r == EXR_ERR_SUCCESS; y += lines) {
        exr_chunk_info_t ci;
        r = exr_read_scanline_chunk_info(c, 0, y, &ci);
        if (r) break;
        r = inited ? exr_decoding_update(c, 0, &ci, &dec) : exr_decoding_initialize(c, 0, &ci, &dec);
        if (r) break;
        inited = 1;
        for (int k = 0; k < dec.channel_count; k++) {
            exr_coding_channel_info_t *cc = &dec.channels[k];
            char nm = cc->channel_name[0];
            int idx = nm == 'R' ? 0 : nm == 'G' ? 1 : nm == 'B' ? 2 : 3;
            cc->decode_to_ptr = (uint8_t *)d->px + ((size_t)(y - d->y0) * w * ch + idx) * bpe;
            cc->user_pixel_stride = ch * bpe;
            cc->user_line_stride = w * ch * bpe;
            cc->user_bytes_per_element = (int16_t)bpe;
            cc->user_data_type = cc->data_type;
        }
        r = exr_decoding_choose_default_routines(c, 0, &dec);
        if (!r) r = exr_decoding_run(c, 0, &dec);
    }
    if (inited) exr_decoding_destroy(c, &dec);
    exr_finish(&c);
    if (r != EXR_ERR_SUCCESS || !d->px) {
        free(d->px);
        d->px = NULL;
        return -1;
    }
    return 0;
}

#endif
