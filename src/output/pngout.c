/* pngout.c -- pixels to a PNG in memory (see pngout.h): the rows filtered
 * here, deflated by ISA-L's igzip (zlib wrapper, one IDAT), the container
 * (signature, IHDR, sRGB, IDAT, IEND, CRCs from zlib's crc32) written here.
 * libpng is no longer on the encode path (the tests decode with it).
 *
 * COMPRESSION CHOICE, by measurement (tests/tools/pngmeasure.c; zlib 1.2.13,
 * libpng 1.6.39, ISA-L 2.30, 2-core AMD EPYC VM shared with a running
 * benchmark, load ~2). Instruction counts, load-independent, one encode:
 *   make B=build/png build/png/tools/pngmeasure
 *   valgrind --tool=callgrind build/png/tools/pngmeasure 1 one SCENE SIZE ENGINE FILTER LEVEL STRAT
 *   callgrind_annotate --inclusive=yes ... | grep -m1 pngout_encode   (and phong_render)
 * Wall clock: median of 9 encodes, `build/png/tools/pngmeasure 9 short`
 * (heavily loaded machine: the ratios hold, the absolute ms are ~2x high).
 * "before" = the libpng encoder this file had (zlib NONE/4 for 8 bit, UP/1
 * for 16 bit), measured with the same harness linked against it.
 *
 *  Mega-instructions (Ir) / bytes          shade Ir  before          ISA-L NONE/1   ISA-L SUB/1   ISA-L UP/1    zlib RLE UP   zlib NONE/1
 *  example 8-bit 512^2                     6.65      43.27/38290     3.31/54274     4.03/42797    3.99/43374    25.81/38937   24.20/55903
 *  example 8-bit 1024^2                    22.42     163.78/95249    10.21/151986   13.75/135455  14.48/147789  105.16/135169 87.48/156600
 *  sRGB 2x2 samples 8-bit 512^2            44.53     41.70/27929     2.78/40768     4.14/46779    4.03/46322    26.88/44413   22.29/41344
 *  sRGB 2x2 samples 8-bit 1024^2           164.54    162.27/78179    8.72/117660    14.13/145850  13.12/136177  97.07/116076  82.58/115225
 *  sRGB 16-bit RGBA 512^2                  105.04    90.76/203474    18.87/329003   16.67/265884  14.33/196467  101.48/323710 75.74/203186(UP/1)
 *  sRGB 16-bit RGBA 1024^2                 416.15    349.43/664997   77.76/1364327  58.93/839200  51.52/640218  399.54/1126218 283.45/664025(UP/1)
 *
 *  Milliseconds (median of 9)              before   ISA-L NONE/1  ISA-L SUB/1  ISA-L UP/1  zlib RLE UP
 *  example 8-bit 512^2                     5.55     0.41          0.48         0.51        2.07
 *  example 8-bit 1024^2                    13.44    1.35          1.76         1.90        8.15
 *  sRGB 2x2 samples 8-bit 512^2            3.50     0.34          0.46         0.47        2.02
 *  sRGB 2x2 samples 8-bit 1024^2           9.94     1.20          1.73         1.71        7.12
 *  sRGB 16-bit RGBA 512^2                  7.59     1.85          2.16         1.92        15.35
 *  sRGB 16-bit RGBA 1024^2                 27.79    7.76          7.82         6.65        57.92
 *
 * Also measured (full table: pngmeasure 9 short): zlib levels 1-4 x
 * default/FILTERED x NONE/SUB/UP, and RLE/HUFFMAN_ONLY x NONE/SUB/UP:
 * FILTERED is zlib's default to within noise at levels 1-3; HUFFMAN_ONLY is
 * 2-3x larger and slower than level 1; RLE is fast only with UP on 8 bit and
 * still 5-8x ISA-L's time. ISA-L level 0 saves 1-3 % of level 1's
 * instructions for files 14-22 % larger, level 2 is within 1 % of level 1
 * in both, level 3 is 3-5x slower for files at most 11 % smaller.
 *
 * Choice, by time x size, with encode <= shading (the float path shades the
 * default 512^2 scene in ~0.65 ms CPU, 1024^2 in ~2.6 ms unloaded; in
 * instructions 6.65 M and 22.4 M, against 3.3 M and 10.2 M to encode):
 * 8 bit: ISA-L level 1, filter NONE -- 13-19x fewer instructions and
 * 8-14x less time than before, files 42-60 % larger than zlib level 4
 * (about zlib level 1's size); SUB/UP are 10-21 % smaller on the default
 * scene but cost 20-35 % more, and are larger on the sRGB one: NONE has
 * the best time x size on 3 of the 4 8-bit images, and is within 8 % of
 * SUB's on the default 512^2 one.
 * 16 bit: ISA-L level 1, filter UP -- the smallest ISA-L file (3-4 %
 * smaller than before), 6-7x fewer instructions, 4x less time.
 * Filtering is done here on the host's bytes (the byte swap after it): at
 * -O3 (mk/png.mk) the filter loops vectorise.
 */
#include "output/pngout.h"

#include <isa-l/igzip_lib.h>
#include <png.h>
#include <string.h>
#include <zlib.h>

#include "util/alloc.h"
#include "util/body.h"
#include "util/pool.h"

struct pngout_params pngout_default_params(unsigned bit_depth)
{
    struct pngout_params p8 = {1, PNG_FILTER_NONE, Z_DEFAULT_STRATEGY, PNGOUT_ENGINE_ISAL, 1, NULL};
    struct pngout_params p16 = {1, PNG_FILTER_UP, Z_DEFAULT_STRATEGY, PNGOUT_ENGINE_ISAL, 1, NULL};
    return bit_depth == 16 ? p16 : p8;
}

static void put32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* One whole chunk (length, type, data, CRC) appended to out. */
static int put_chunk(struct body *out, const char *type, const unsigned char *data, uint32_t n)
{
    unsigned char *p = (unsigned char *)body_reserve(out, (size_t)n + 12, NULL);
    if (!p) return -1;
    put32(p, n);
    memcpy(p + 4, type, 4);
    if (n) memcpy(p + 8, data, n);
    put32(p + 8 + n, (uint32_t)crc32(0, p + 4, n + 4));
    body_commit(out, (size_t)n + 12);
    return 0;
}

/* The compressor behind one IDAT: zlib or ISA-L, fed filtered rows in
 * blocks, writing straight into out. */
struct squeeze {
    int engine;
    z_stream z;
    struct isal_zstream *iz;
    unsigned char *level_buf;
    int started;
    int primed; /* ISA-L: the stream has had its first bytes (see PRIME) */
};

static voidpf z_alloc_cb(voidpf opaque, uInt n, uInt size)
{
    (void)opaque;
    return mem_calloc(n, size);
}

static void z_free_cb(voidpf opaque, voidpf p)
{
    (void)opaque;
    mem_free(p);
}

static int squeeze_init(struct squeeze *s, const struct pngout_params *pp, bool raw)
{
    memset(s, 0, sizeof *s);
    s->engine = pp->engine;
    if (s->engine == PNGOUT_ENGINE_ISAL) {
        if (pp->level < 0 || pp->level > ISAL_DEF_MAX_LEVEL) return -1;
        s->iz = mem_calloc(1, sizeof *s->iz);
        if (!s->iz) return -1;
        isal_deflate_init(s->iz);
        static const uint32_t lbs[] = {ISAL_DEF_LVL0_DEFAULT, ISAL_DEF_LVL1_DEFAULT,
                                       ISAL_DEF_LVL2_DEFAULT, ISAL_DEF_LVL3_DEFAULT};
        s->iz->level = (uint32_t)pp->level;
        s->iz->level_buf_size = lbs[pp->level];
        /* Zeroed, as the stream above, so that nothing of an earlier
         * image is even there to be read. (It was not what made the same
         * pixels deflate to other bytes: that is the stream's address, see
         * squeeze_isal().) */
        s->level_buf = mem_calloc(1, lbs[pp->level]);
        if (!s->level_buf) return -1;
        s->iz->level_buf = s->level_buf;
        s->iz->gzip_flag = raw ? IGZIP_DEFLATE : IGZIP_ZLIB;
        s->iz->flush = NO_FLUSH;
        return 0;
    }
    s->z.zalloc = z_alloc_cb;
    s->z.zfree = z_free_cb;
    if (deflateInit2(&s->z, pp->level, Z_DEFLATED, 15, 8, pp->strategy) != Z_OK) return -1;
    s->started = 1;
    return 0;
}

static void squeeze_end(struct squeeze *s)
{
    if (s->started) deflateEnd(&s->z);
    mem_free(s->level_buf);
    mem_free(s->iz);
}

/* How a block passed to squeeze() ends its stream. */
enum squeeze_end { SQ_MORE, SQ_PART, SQ_LAST };

static const size_t out_chunk = 64 * 1024;

static int squeeze_isal(struct squeeze *s, const unsigned char *in, size_t n,
                        enum squeeze_end end, struct body *out)
{
    int last = end == SQ_LAST;
    struct isal_zstream *z = s->iz;
    z->next_in = (uint8_t *)(uintptr_t)in;
    z->avail_in = (uint32_t)n;
    z->end_of_stream = last ? 1 : 0;
    z->flush = end == SQ_PART ? SYNC_FLUSH : NO_FLUSH;
    for (;;) {
        unsigned char *p = (unsigned char *)body_reserve(out, out_chunk, NULL);
        if (!p) return -1;
        z->next_out = p;
        z->avail_out = (uint32_t)out_chunk;
        if (isal_deflate(z) != COMP_OK) return -1;
        body_commit(out, out_chunk - z->avail_out);
        if (last ? z->internal_state.state == ZSTATE_END
                 : z->avail_in == 0 && z->avail_out != 0 &&
                       (end == SQ_MORE || z->internal_state.state == ZSTATE_NEW_HDR))
            return 0;
    }
}

/* Why a stream's first bytes are deflated on their own (ISA-L 2.30, the
 * igzip in Debian 12): its level 1-2 body loop (isal_deflate_icf_body_hash_hist_*,
 * igzip_icf_body_h1_gr_bt.asm), entered with no match history, takes a
 * first-byte path that hashes the wrong register for the third position:
 * not the input bytes but the isal_zstream pointer shifted right by 16. That
 * position is filed in a hash bucket chosen by the stream's heap address, so
 * whether later bytes find it (or a false candidate) -- the match choice, and
 * so the deflate bytes -- depends on where mem_calloc() put the stream: on
 * what the process allocated before, on the thread's arena and on ASLR. The
 * output is valid deflate either way (every candidate is compared), which is
 * why decoded pixels never differed, and memcheck cannot see it (the
 * register holds a defined value). Small images are hit most: their hash
 * table is shrunk to the input's size, so the stray bucket collides often.
 * The body loop is skipped while the input still in hand is no more than
 * its flushing look-ahead (16 bytes), and the finish code that handles such
 * a short input hashes its first byte correctly and records the history; so
 * the first PRIME bytes are deflated alone and flushed (byte-aligned, not
 * final), and the body never starts without history. This costs a few bytes
 * per part, the same on every run; tests/unit/test_pngdet.c puts the stream
 * at a thousand addresses and checks the bytes never change. */
#define PRIME 8

/* Compresses n bytes, appending to out. SQ_MORE: more input follows;
 * SQ_PART (ISA-L raw parts only): the part ends byte-aligned, its blocks not
 * final, so that the next part's deflate data can follow it; SQ_LAST: the
 * final block (and, for a whole zlib stream, its trailer). */
static int squeeze(struct squeeze *s, const unsigned char *in, size_t n, enum squeeze_end end,
                   struct body *out)
{
    const size_t chunk = out_chunk;
    int last = end == SQ_LAST;
    if (s->engine == PNGOUT_ENGINE_ISAL) {
        if (!s->primed && n > PRIME) {
            s->primed = 1;
            if (squeeze_isal(s, in, PRIME, SQ_PART, out)) return -1;
            in += PRIME;
            n -= PRIME;
        }
        s->primed = 1;
        return squeeze_isal(s, in, n, end, out);
    }
    z_stream *z = &s->z;
    z->next_in = (Bytef *)(uintptr_t)in;
    z->avail_in = (uInt)n;
    for (;;) {
        unsigned char *p = (unsigned char *)body_reserve(out, chunk, NULL);
        if (!p) return -1;
        z->next_out = p;
        z->avail_out = (uInt)chunk;
        int r = deflate(z, last ? Z_FINISH : Z_NO_FLUSH);
        body_commit(out, chunk - z->avail_out);
        if (r == Z_STREAM_END) return 0;
        if (r != Z_OK && r != Z_BUF_ERROR) return -1;
        if (!last && z->avail_in == 0 && z->avail_out != 0) return 0;
    }
}

static int pick_filter(int mask)
{
    if (mask & PNG_FILTER_NONE) return 0;
    if (mask & PNG_FILTER_SUB) return 1;
    if (mask & PNG_FILTER_UP) return 2;
    if (mask & PNG_FILTER_PAETH) return 4;
    return 0;
}

static unsigned paeth(unsigned a, unsigned b, unsigned c)
{
    int p = (int)a + (int)b - (int)c;
    int pa = p > (int)a ? p - (int)a : (int)a - p;
    int pb = p > (int)b ? p - (int)b : (int)b - p;
    int pc = p > (int)c ? p - (int)c : (int)c - p;
    return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

/* One row: the filter type byte, then the filtered bytes of cur (prev is
 * the row above, in file byte order, or zeros). */
static void filter_row(int f, const unsigned char *restrict cur,
                       const unsigned char *restrict prev, size_t n, size_t bpp,
                       unsigned char *restrict dst)
{
    *dst++ = (unsigned char)f;
    switch (f) {
    case 1:
        memcpy(dst, cur, bpp);
        for (size_t i = bpp; i < n; i++) dst[i] = (unsigned char)(cur[i] - cur[i - bpp]);
        break;
    case 2:
        for (size_t i = 0; i < n; i++) dst[i] = (unsigned char)(cur[i] - prev[i]);
        break;
    case 4:
        for (size_t i = 0; i < bpp; i++) dst[i] = (unsigned char)(cur[i] - prev[i]);
        for (size_t i = bpp; i < n; i++)
            dst[i] = (unsigned char)(cur[i] - paeth(cur[i - bpp], prev[i], prev[i - bpp]));
        break;
    default:
        memcpy(dst, cur, n);
    }
}

static int host_is_little_endian(void)
{
    const uint16_t one = 1;
    unsigned char b;
    memcpy(&b, &one, 1);
    return b == 1;
}

/* One part of the IDAT data: rows y0..y1-1 filtered and deflated into out.
 * ISA-L parts are raw deflate (pngout_encode joins them under one zlib
 * header, adler32 combined); a zlib-engine image is one part, a whole zlib
 * stream. */
struct part {
    const struct pngout_image *im;
    const struct pngout_params *pp;
    uint32_t y0, y1;
    bool last; /* the stream's last part */
    struct body out;
    uint32_t adler; /* ISA-L: of the filtered bytes */
    size_t nraw;    /* filtered bytes */
    int rc;
};

static void deflate_part(struct part *pt)
{
    const struct pngout_image *im = pt->im;
    size_t bpp = (size_t)(im->alpha ? 4 : 3) * (im->bit_depth / 8);
    size_t stride = (size_t)im->width * bpp;
    int f = pick_filter(pt->pp->filters);
    int swap = im->bit_depth == 16 && host_is_little_endian();
    /* rows are filtered into blocks of about 256 KiB before compression */
    size_t rows_per_block = (256 * 1024) / (stride + 1);
    if (rows_per_block < 1) rows_per_block = 1;
    size_t blocksz = rows_per_block * (stride + 1);
    /* the row above the image's first is zeros; a later part's first row is
     * filtered against the row above it in the image, as one stream would */
    unsigned char *zeros = pt->y0 == 0 ? mem_calloc(1, stride) : NULL;
    unsigned char *block = mem_alloc(blocksz);
    struct squeeze s;
    bool raw = pt->pp->engine == PNGOUT_ENGINE_ISAL;
    int rc = squeeze_init(&s, pt->pp, raw);
    if (!block || (pt->y0 == 0 && !zeros)) rc = -1;
    uint32_t adler = 1;
    const unsigned char *src = (const unsigned char *)im->pixels + stride * pt->y0;
    size_t fill = 0;
    for (uint32_t y = pt->y0; y < pt->y1 && rc == 0; y++, src += stride) {
        /* Every filter works byte by byte against bytes at the same offset
         * mod 2 (bpp is even at 16 bit), so filtering the host's bytes and
         * then swapping each pair equals filtering the big-endian bytes: no
         * converted copy of the rows is needed. */
        unsigned char *dst = block + fill;
        filter_row(f, src, y ? src - stride : zeros, stride, bpp, dst);
        if (swap)
            for (size_t i = 1; i < stride; i += 2) {
                unsigned char t = dst[i];
                dst[i] = dst[i + 1];
                dst[i + 1] = t;
            }
        fill += stride + 1;
        int end = y + 1 == pt->y1;
        if (fill + stride + 1 > blocksz || end) {
            if (raw) adler = isal_adler32(adler, block, fill);
            pt->nraw += fill;
            rc = squeeze(&s, block, fill, !end ? SQ_MORE : pt->last ? SQ_LAST : SQ_PART,
                         &pt->out);
            fill = 0;
        }
    }
    squeeze_end(&s);
    mem_free(block);
    mem_free(zeros);
    pt->adler = adler;
    pt->rc = rc;
}

/* Parts of about 384 KiB of pixels each (at most 16): a 512x512 RGB image is
 * two. The split depends on the image only, never on the threads, so that a
 * request's PNG is the same bytes however busy the server is. Each part
 * starts without the previous part's history, which costs ~1 % in size. */
#define PART_BYTES (384u * 1024)
#define MAX_PARTS 16

static size_t raw_bytes(const struct pngout_image *im)
{
    return (size_t)im->width * im->height * (im->alpha ? 4 : 3) * (im->bit_depth / 8);
}

static unsigned parts_for(const struct pngout_image *im, const struct pngout_params *pp)
{
    if (pp->engine != PNGOUT_ENGINE_ISAL) return 1;
    size_t n = raw_bytes(im) / PART_BYTES;
    if (n > MAX_PARTS) n = MAX_PARTS;
    if (n > im->height) n = im->height;
    return n < 1 ? 1 : (unsigned)n;
}

/* A task of the pool: one part. */
static void part_task(void *arg, unsigned i) { deflate_part((struct part *)arg + i); }

/* Everything after the signature and IHDR/sRGB: one IDAT, then IEND. */
static int write_idat(const struct pngout_image *im, const struct pngout_params *pp,
                      struct body *out)
{
    unsigned nparts = parts_for(im, pp);
    struct part parts[MAX_PARTS];
    for (unsigned i = 0; i < nparts; i++) {
        parts[i] = (struct part){im, pp, (uint32_t)((uint64_t)im->height * i / nparts),
                                 (uint32_t)((uint64_t)im->height * (i + 1) / nparts),
                                 i + 1 == nparts, {0}, 1, 0, 0};
        body_init(&parts[i].out, SIZE_MAX - 1);
    }
    /* a first guess at each part's size saves most regrowth: a sphere on a
     * flat background compresses to a few percent of the raw bytes */
    for (unsigned i = 0; i < nparts; i++)
        body_reserve(&parts[i].out, raw_bytes(im) / nparts / 8 + 65536, NULL);
    /* The parts go to the pool's workers and this thread, whichever is
     * free (a part's bytes do not depend on which). From two parts on: with
     * the workers already running, handing a part over costs a wake-up, not
     * a thread's start (bench/RESULTS.md has the encode times). */
    unsigned want = nparts < 2 ? 1 : pp->threads < nparts ? pp->threads : nparts;
    pool_for(pp->pool, nparts, want, part_task, parts);

    int rc = 0;
    size_t data = 0;
    for (unsigned i = 0; i < nparts; i++) {
        rc |= parts[i].rc;
        data += parts[i].out.len;
    }
    bool joined = pp->engine == PNGOUT_ENGINE_ISAL;
    size_t n = data + (joined ? 6 : 0); /* raw parts: a zlib header and the adler32 */
    unsigned char *p = rc == 0 && n <= 0x7fffffffu
                           ? (unsigned char *)body_reserve(out, n + 12, NULL)
                           : NULL;
    if (p) {
        put32(p, (uint32_t)n);
        memcpy(p + 4, "IDAT", 4);
        unsigned char *q = p + 8;
        uint32_t adler = 1;
        if (joined) {
            *q++ = 0x78; /* deflate, 32 KiB window */
            *q++ = 0x01; /* fastest; (0x78 << 8 | 0x01) % 31 == 0 */
        }
        for (unsigned i = 0; i < nparts; i++) {
            memcpy(q, parts[i].out.data, parts[i].out.len);
            q += parts[i].out.len;
            adler = (uint32_t)adler32_combine(adler, parts[i].adler, (z_off_t)parts[i].nraw);
        }
        if (joined) {
            put32(q, adler);
            q += 4;
        }
        put32(q, (uint32_t)crc32(0, p + 4, (uInt)(n + 4)));
        body_commit(out, n + 12);
    }
    for (unsigned i = 0; i < nparts; i++) body_free(&parts[i].out);
    if (!p) return -1;
    return put_chunk(out, "IEND", NULL, 0);
}

int pngout_encode(const struct pngout_image *im, const struct pngout_params *params, char **png,
                  size_t *len)
{
    *png = NULL;
    *len = 0;
    if (!im || !im->pixels || im->width == 0 || im->height == 0 ||
        im->width > 0x7fffffffu || im->height > 0x7fffffffu ||
        (im->bit_depth != 8 && im->bit_depth != 16))
        return -1;
    struct pngout_params pp = params ? *params : pngout_default_params(im->bit_depth);
    struct body out;
    body_init(&out, SIZE_MAX - 1);
    /* the container around the parts' data; write_idat reserves the rest */
    if (!body_reserve(&out, 4096, NULL)) return -1;
    static const unsigned char sig[8] = {137, 'P', 'N', 'G', '\r', '\n', 26, '\n'};
    unsigned char ihdr[13];
    put32(ihdr, im->width);
    put32(ihdr + 4, im->height);
    ihdr[8] = (unsigned char)im->bit_depth;
    ihdr[9] = im->alpha ? 6 : 2; /* colour type RGBA / RGB */
    ihdr[10] = ihdr[11] = ihdr[12] = 0; /* deflate, adaptive filtering, no interlace */
    unsigned char intent = 0; /* perceptual */
    if (body_append(&out, sig, sizeof sig) != BODY_OK || put_chunk(&out, "IHDR", ihdr, 13) ||
        (im->srgb && put_chunk(&out, "sRGB", &intent, 1)) || write_idat(im, &pp, &out)) {
        body_free(&out);
        return -1;
    }
    *png = body_take(&out, len);
    return 0;
}
