/* exr.c -- OpenEXR through OpenEXRCore, into memory (see exr.h).
 *
 * OpenEXRCore writes through a pwrite-like callback (exr_write_func_ptr_t):
 * the header in order, the chunks, and at exr_finish the chunk offset table
 * back at its place after the header. The callback keeps a growable buffer
 * and writes each piece at its offset. Each chunk's rows are asked of the
 * row source into a chunk-sized band, packed and ZIP-compressed here (the
 * predictor and deflate of OpenEXR's ZIP, with ISA-L: see "one ZIP chunk"),
 * on the pool's lanes; the chunks are then handed to the library in order
 * on the calling thread (exr_write_scanline_chunk), which writes them and
 * the offset table.
 *
 * The library is loaded on the first EXR (dlopen of the soname the build
 * found, EXR_SONAME), not at start-up: `phong`, which starts once per image,
 * would otherwise map it, and the zlib it needs, for every PNG too. Its
 * functions are called through the table `lib`, filled once.
 */
#include "output/exr.h"

#include <dlfcn.h>
#include <isa-l/igzip_lib.h>
#include <math.h>
#include <openexr.h>
#include <pthread.h>
#include <stdatomic.h>
#include <string.h>

#include "util/alloc.h"
#include "util/body.h"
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

/* GCC only: clang 14's __builtin_cpu_supports does not know "f16c" (its
 * builds, the fuzzers', take the loop above) */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define HAVE_X86_PATHS 1
#include <immintrin.h>

/* The same patterns four at a time with the CPU's own conversions, where it
 * has F16C (and AVX2): |v| is rounded to float toward zero (the nearest
 * float, stepped down one where it came out above |v|), its last bit set
 * where that was inexact (round to odd), and the float rounded to half to
 * nearest even by VCVTPS2PH. Rounding to odd first and to nearest after is
 * a single correct rounding when the first format has at least two more
 * bits than the second (float's 24 against half's 11, subnormal halves
 * included), so the double's nearest half comes out, as half_of gives it;
 * the sign is put back and a NaN is 0x7e00, as there. The tail of fewer
 * than four goes through half_of. */
__attribute__((target("avx2,f16c"))) static void pack_half_f16c(const double *v, size_t n, uint16_t *h)
{
    const __m256i abs_mask = _mm256_set1_epi64x(INT64_MAX);
    const __m256i low_dwords = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    const __m128i one = _mm_set1_epi32(1), sign_bit = _mm_set1_epi32(0x8000), qnan = _mm_set1_epi32(0x7e00);
    size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        __m256i x = _mm256_loadu_si256((const __m256i *)(const void *)(v + i));
        __m256d a = _mm256_castsi256_pd(_mm256_and_si256(x, abs_mask));
        __m128i f = _mm_castps_si128(_mm256_cvtpd_ps(a));
        /* 64-bit lane masks and fields narrowed to the four 32-bit lanes */
        __m256i up = _mm256_castpd_si256(_mm256_cmp_pd(_mm256_cvtps_pd(_mm_castsi128_ps(f)), a, _CMP_GT_OQ));
        f = _mm_add_epi32(f, _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(up, low_dwords)));
        __m256i inexact =
            _mm256_castpd_si256(_mm256_cmp_pd(_mm256_cvtps_pd(_mm_castsi128_ps(f)), a, _CMP_NEQ_UQ));
        f = _mm_or_si128(f, _mm_and_si128(_mm256_castsi256_si128(_mm256_permutevar8x32_epi32(inexact, low_dwords)),
                                          one));
        __m128i r = _mm_cvtepu16_epi32(_mm_cvtps_ph(_mm_castsi128_ps(f), _MM_FROUND_TO_NEAREST_INT));
        __m256i hi = _mm256_srli_epi64(x, 48);
        r = _mm_or_si128(r, _mm_and_si128(_mm256_castsi256_si128(_mm256_permutevar8x32_epi32(hi, low_dwords)),
                                          sign_bit));
        __m256i nan = _mm256_castpd_si256(_mm256_cmp_pd(a, a, _CMP_UNORD_Q));
        r = _mm_blendv_epi8(r, qnan, _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(nan, low_dwords)));
        _mm_storel_epi64((__m128i *)(void *)(h + i), _mm_packus_epi32(r, r));
    }
    for (; i < n; i++) h[i] = half_of(v[i]);
}

/* The floats nearest v, eight at a time: VCVTPD2PS rounds as the scalar
 * conversion does (the MXCSR's mode, nearest even), a NaN stays a quiet
 * NaN, so the bits are the loop's below. */
__attribute__((target("avx"))) static void pack_float_avx(const double *v, size_t n, float *f)
{
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        __m128 a = _mm256_cvtpd_ps(_mm256_loadu_pd(v + i));
        __m128 b = _mm256_cvtpd_ps(_mm256_loadu_pd(v + i + 4));
        _mm_storeu_ps(f + i, a);
        _mm_storeu_ps(f + i + 4, b);
    }
    for (; i < n; i++) f[i] = (float)v[i];
}
#endif

void exrout_pack(const double *v, size_t n, unsigned bits, void *dst)
{
    if (bits == 16) {
#ifdef HAVE_X86_PATHS
        if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("f16c")) {
            pack_half_f16c(v, n, dst);
            return;
        }
#endif
        pack_half(v, n, dst);
    } else {
        float *f = dst;
#ifdef HAVE_X86_PATHS
        if (__builtin_cpu_supports("avx")) {
            pack_float_avx(v, n, f);
            return;
        }
#endif
        for (size_t i = 0; i < n; i++) f[i] = (float)v[i];
    }
}

/* ---- the library, loaded on first use ---- */

#define EXR_FUNCTIONS(X) \
    X(exr_add_channel) \
    X(exr_add_part) \
    X(exr_finish) \
    X(exr_get_scanlines_per_chunk) \
    X(exr_initialize_required_attr) \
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
    size_t limit; /* bytes at and past this are counted, not kept (a stream's prefix) */
    size_t total; /* where the file ends */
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
    uint64_t asked = sz;
    size_t end = (size_t)offset + (size_t)sz;
    if (end > s->total) s->total = end;
    if (end > s->limit) {
        /* a stream's chunks: only where the file ends matters */
        if ((size_t)offset >= s->limit) return (int64_t)asked;
        sz = s->limit - (size_t)offset;
        end = s->limit;
    }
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
    return (int64_t)asked;
}

/* OpenEXRCore reports every failure through the return codes too */
static void quiet(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    (void)ctxt;
    (void)code;
    (void)msg;
}

/* ---- one ZIP chunk ---- */

/* OpenEXR's ZIP (and ZIPS) chunk, as OpenEXRCore's internal_zip.c writes it
 * (apply_zip_impl, 3.1) and every OpenEXR reader undoes it: the chunk's
 * packed bytes (per scanline, per channel in the header's alphabetical
 * order, the values little-endian), split into the bytes at even offsets
 * followed by those at odd offsets, each byte but the first replaced by its
 * difference to the one before plus 128 (mod 256), the whole a zlib stream;
 * a stream not shorter than the packed bytes is not used and the packed
 * bytes are stored instead (a reader takes a chunk whose size is the
 * unpacked size as uncompressed). The zlib stream is ISA-L's level 1
 * deflate, as the PNG's (api/CHOICES.md 41): any zlib stream of those bytes
 * is the same chunk to a reader, and ISA-L's is made in a fraction of
 * zlib's level 1 time (bench/RESULTS.md, the EXR row). */

/* Channel c of one row of w values (ch interleaved) as pack_rows puts it:
 * at lo, or split between lo and hi. */
static inline void pack_channel(const unsigned char *row, uint32_t w, unsigned ch, unsigned c, unsigned bits,
                                bool split, unsigned char *lo, unsigned char *hi)
{
    if (bits == 16) {
        const uint16_t *v = (const uint16_t *)(const void *)row + c;
        for (uint32_t x = 0; x < w; x++) {
            uint16_t h = v[(size_t)x * ch];
            if (split) {
                lo[x] = (unsigned char)h;
                hi[x] = (unsigned char)(h >> 8);
            } else {
                lo[2 * (size_t)x] = (unsigned char)h;
                lo[2 * (size_t)x + 1] = (unsigned char)(h >> 8);
            }
        }
    } else {
        const float *v = (const float *)(const void *)row + c;
        for (uint32_t x = 0; x < w; x++) {
            uint32_t u;
            memcpy(&u, &v[(size_t)x * ch], sizeof u);
            if (split) {
                lo[2 * (size_t)x] = (unsigned char)u;
                lo[2 * (size_t)x + 1] = (unsigned char)(u >> 16);
                hi[2 * (size_t)x] = (unsigned char)(u >> 8);
                hi[2 * (size_t)x + 1] = (unsigned char)(u >> 24);
            } else {
                for (int b = 0; b < 4; b++) lo[4 * (size_t)x + b] = (unsigned char)(u >> 8 * b);
            }
        }
    }
}

/* pack_rows for a channel count known where it is compiled (ch 3 and 4
 * inline their own copies, whose strided loads vectorise) */
static inline void pack_rows_ch(const unsigned char *px, size_t stride, uint32_t w, uint32_t n, unsigned ch,
                                unsigned bits, bool split, unsigned char *out, size_t half)
{
    size_t bpe = bits / 8, run = (size_t)w * (split ? bpe / 2 : bpe);
    unsigned char *lo = out, *hi = out + half;
    for (uint32_t k = 0; k < n; k++)
        for (unsigned c = ch; c-- > 0;) {
            pack_channel(px + stride * k, w, ch, c, bits, split, lo, hi);
            lo += run;
            hi += run;
        }
}

/* The packed bytes of n rows of interleaved values (R, G, B (, A), row k at
 * px + k * stride): the channels from the last to the first, which is the
 * alphabetical order A, B, G, R (or B, G, R). split: the even-offset bytes
 * at out, the odd-offset ones at out + half (every value has an even size,
 * so a half value's low byte, a float's bytes 0 and 2, go first); else the
 * packed bytes themselves. */
#ifdef HAVE_X86_PATHS
/* The byte shuffle (PSHUFB's control) that takes channel c of four pixels
 * out of the v-th of their ch 16-byte vectors: its even-offset bytes (a
 * float's bytes 0 and 2) to bytes 2k, 2k + 1 and its odd-offset ones to 8 +
 * 2k, 8 + 2k + 1 for pixel k, where that value lies in vector v; 0x80 (a
 * zero byte) elsewhere, so that the ch shuffles of a channel OR together. */
static inline void split_mask(unsigned ch, unsigned c, unsigned v, unsigned char mb[16])
{
    memset(mb, 0x80, 16);
    for (unsigned k = 0; k < 4; k++) {
        unsigned i = k * ch + c; /* pixel k's channel c among the 4 ch values */
        if (i / 4 != v) continue;
        unsigned char b = (unsigned char)(i % 4 * 4);
        mb[2 * k] = b, mb[2 * k + 1] = (unsigned char)(b + 2);
        mb[8 + 2 * k] = (unsigned char)(b + 1), mb[8 + 2 * k + 1] = (unsigned char)(b + 3);
    }
}

/* The float split four pixels at a time with SSSE3's byte shuffle: the ch
 * vectors of four pixels' values, each shuffled into every channel's eight
 * even-offset and eight odd-offset bytes (the same bytes as pack_channel's,
 * whose loop does the last w % 4 pixels). */
__attribute__((target("ssse3"), always_inline)) static inline void
split_float_ch(const unsigned char *px, size_t stride, uint32_t w, uint32_t n, unsigned ch, unsigned char *out,
               size_t half)
{
    __m128i m[4][4];
    for (unsigned c = 0; c < ch; c++)
        for (unsigned v = 0; v < ch; v++) {
            unsigned char mb[16];
            split_mask(ch, c, v, mb);
            memcpy(&m[c][v], mb, sizeof mb);
        }
    size_t plane = (size_t)w * 2; /* a channel's bytes in each half, per row */
    uint32_t w4 = w & ~UINT32_C(3);
    for (uint32_t k = 0; k < n; k++) {
        const unsigned char *row = px + stride * k;
        unsigned char *lo = out + plane * ch * k, *hi = out + half + plane * ch * k;
        for (uint32_t x = 0; x < w4; x += 4) {
            __m128i src[4];
            for (unsigned v = 0; v < ch; v++)
                src[v] = _mm_loadu_si128((const __m128i *)(const void *)(row + ((size_t)x * ch + 4 * v) * 4));
            for (unsigned c = 0; c < ch; c++) {
                __m128i r = _mm_shuffle_epi8(src[0], m[c][0]);
                for (unsigned v = 1; v < ch; v++) r = _mm_or_si128(r, _mm_shuffle_epi8(src[v], m[c][v]));
                size_t at = plane * (ch - 1 - c) + 2 * (size_t)x;
                _mm_storel_epi64((__m128i *)(void *)(lo + at), r);
                _mm_storel_epi64((__m128i *)(void *)(hi + at), _mm_unpackhi_epi64(r, r));
            }
        }
        if (w4 < w)
            for (unsigned c = 0; c < ch; c++) {
                size_t at = plane * (ch - 1 - c) + 2 * (size_t)w4;
                pack_channel(row + (size_t)w4 * ch * 4, w - w4, ch, c, 32, true, lo + at, hi + at);
            }
    }
}

/* split_float_ch eight pixels at a time with AVX2: pixels x..x+3 in the low
 * lane of each vector and x+4..x+7 in the high one, the same shuffle in
 * both lanes (VPSHUFB keeps to its lane), then the lanes' halves put side
 * by side (the even-offset bytes of the eight pixels, then the odd). The
 * last w % 8 pixels go through pack_channel. */
__attribute__((target("avx2"), always_inline)) static inline void
split_float8_ch(const unsigned char *px, size_t stride, uint32_t w, uint32_t n, unsigned ch, unsigned char *out,
                size_t half)
{
    __m256i m[4][4];
    for (unsigned c = 0; c < ch; c++)
        for (unsigned v = 0; v < ch; v++) {
            unsigned char mb[16];
            split_mask(ch, c, v, mb);
            __m128i m128;
            memcpy(&m128, mb, sizeof mb);
            m[c][v] = _mm256_broadcastsi128_si256(m128);
        }
    size_t plane = (size_t)w * 2; /* a channel's bytes in each half, per row */
    uint32_t w8 = w & ~UINT32_C(7);
    for (uint32_t k = 0; k < n; k++) {
        const unsigned char *row = px + stride * k;
        unsigned char *lo = out + plane * ch * k, *hi = out + half + plane * ch * k;
        for (uint32_t x = 0; x < w8; x += 8) {
            const unsigned char *a = row + (size_t)x * ch * 4, *b = a + (size_t)ch * 16;
            __m256i src[4];
            for (unsigned v = 0; v < ch; v++)
                src[v] = _mm256_inserti128_si256(
                    _mm256_castsi128_si256(_mm_loadu_si128((const __m128i *)(const void *)(a + 16 * v))),
                    _mm_loadu_si128((const __m128i *)(const void *)(b + 16 * v)), 1);
            for (unsigned c = 0; c < ch; c++) {
                __m256i r = _mm256_shuffle_epi8(src[0], m[c][0]);
                for (unsigned v = 1; v < ch; v++) r = _mm256_or_si256(r, _mm256_shuffle_epi8(src[v], m[c][v]));
                r = _mm256_permute4x64_epi64(r, 0xd8); /* qwords 0, 2, 1, 3 */
                size_t at = plane * (ch - 1 - c) + 2 * (size_t)x;
                _mm_storeu_si128((__m128i *)(void *)(lo + at), _mm256_castsi256_si128(r));
                _mm_storeu_si128((__m128i *)(void *)(hi + at), _mm256_extracti128_si256(r, 1));
            }
        }
        if (w8 < w)
            for (unsigned c = 0; c < ch; c++) {
                size_t at = plane * (ch - 1 - c) + 2 * (size_t)w8;
                pack_channel(row + (size_t)w8 * ch * 4, w - w8, ch, c, 32, true, lo + at, hi + at);
            }
    }
}

__attribute__((target("avx2"))) static void split_float_avx2(const unsigned char *px, size_t stride, uint32_t w,
                                                             uint32_t n, unsigned ch, unsigned char *out,
                                                             size_t half)
{
    if (ch == 3) split_float8_ch(px, stride, w, n, 3, out, half);
    else split_float8_ch(px, stride, w, n, 4, out, half);
}

/* split_float_ch with ch a constant, so that its loops over the vectors
 * and channels unroll */
__attribute__((target("ssse3"))) static void split_float_ssse3(const unsigned char *px, size_t stride, uint32_t w,
                                                               uint32_t n, unsigned ch, unsigned char *out,
                                                               size_t half)
{
    if (ch == 3) split_float_ch(px, stride, w, n, 3, out, half);
    else split_float_ch(px, stride, w, n, 4, out, half);
}
#endif

static void pack_rows(const unsigned char *px, size_t stride, uint32_t w, uint32_t n, unsigned ch,
                      unsigned bits, bool split, unsigned char *out, size_t half)
{
#ifdef HAVE_X86_PATHS
    if (bits == 32 && split && __builtin_cpu_supports("avx2")) {
        split_float_avx2(px, stride, w, n, ch, out, half);
        return;
    }
    if (bits == 32 && split && __builtin_cpu_supports("ssse3")) {
        split_float_ssse3(px, stride, w, n, ch, out, half);
        return;
    }
#endif
    if (ch == 3) pack_rows_ch(px, stride, w, n, 3, bits, split, out, half);
    else pack_rows_ch(px, stride, w, n, 4, bits, split, out, half);
}

/* ZIP's predictor, from in to out (n >= 1): out[0] = in[0], then each byte's
 * difference to the one before it, plus 128 (unsigned char arithmetic is
 * mod 256). */
static inline __attribute__((always_inline)) void predict_body(const unsigned char *in, size_t n,
                                                               unsigned char *out)
{
    out[0] = in[0];
    for (size_t i = 1; i < n; i++) out[i] = (unsigned char)(in[i] - in[i - 1] + 128);
}

#ifdef HAVE_X86_PATHS
/* the same loop 32 bytes at a time */
__attribute__((target("avx2"))) static void predict_avx2(const unsigned char *in, size_t n, unsigned char *out)
{
    predict_body(in, n, out);
}
#endif

static void predict(const unsigned char *in, size_t n, unsigned char *out)
{
#ifdef HAVE_X86_PATHS
    if (__builtin_cpu_supports("avx2")) {
        predict_avx2(in, n, out);
        return;
    }
#endif
    predict_body(in, n, out);
}

/* The same stream start as the PNG's: ISA-L's level 1 body, entered without
 * history, hashes a heap address into its table, so that its match choice
 * (the bytes, never their meaning) would depend on where the stream was
 * allocated; the first PRIME bytes are deflated and flushed on their own so
 * that the body never starts without history (pngout.c, PRIME, says how
 * this was found; test_pngdet and test_exr check the bytes at many stream
 * addresses). */
#define PRIME 8

/* One lane's ISA-L stream and its level buffer, kept from chunk to chunk. */
struct zip_lane {
    struct isal_zstream z;
    unsigned char *level_buf;
};

/* in[0..n) as a zlib stream at out, if it takes at most cap bytes: 0 with
 * its size in *len, 1 when it does not fit (or ISA-L refused). */
static int zip_deflate(struct zip_lane *zl, const unsigned char *in, size_t n, unsigned char *out,
                       size_t cap, size_t *len)
{
    struct isal_zstream *z = &zl->z;
    isal_deflate_init(z);
    z->level = 1;
    z->level_buf = zl->level_buf;
    z->level_buf_size = ISAL_DEF_LVL1_DEFAULT;
    z->gzip_flag = IGZIP_ZLIB;
    z->next_out = out;
    z->avail_out = (uint32_t)cap;
    if (n > PRIME) {
        z->next_in = (uint8_t *)(uintptr_t)in;
        z->avail_in = PRIME;
        z->flush = SYNC_FLUSH;
        z->end_of_stream = 0;
        if (isal_deflate(z) != COMP_OK || z->avail_in != 0 ||
            z->internal_state.state != ZSTATE_NEW_HDR)
            return 1; /* the flush did not fit */
        in += PRIME;
        n -= PRIME;
    }
    z->next_in = (uint8_t *)(uintptr_t)in;
    z->avail_in = (uint32_t)n;
    z->flush = NO_FLUSH;
    z->end_of_stream = 1;
    if (isal_deflate(z) != COMP_OK || z->internal_state.state != ZSTATE_END) return 1;
    *len = cap - z->avail_out;
    return 0;
}

/* One chunk's bytes as they go into the file, mem_alloc'd. */
struct chunk {
    void *data;
    uint64_t len;
};

/* The chunks' compression, shared by the lanes: each lane takes the next
 * chunk not yet taken until none is left or one has failed. */
struct compress {
    const struct exrout_image *im;
    const struct exrout_rows *src;
    uint32_t lines, nchunks;
    struct chunk *chunks;
    atomic_uint next;  /* the next chunk to take */
    atomic_int failed; /* a lane failed: the others stop */
    int rc;            /* the first failure: a fill's value, or EXROUT_NO_MEMORY (under failed) */
    size_t keep;       /* the chunks' bytes kept while they take at most this (SIZE_MAX: all) */
    atomic_size_t kept;
    atomic_int dropped; /* past keep: no chunk keeps its bytes, only its length */
};

static void compress_fail(struct compress *cp, int rc)
{
    int expected = 0;
    if (atomic_compare_exchange_strong(&cp->failed, &expected, 1)) cp->rc = rc;
}

/* A lane's buffers, each of one chunk: the rows as fill makes them, the
 * split bytes (then the deflate stream), the predicted bytes. */
struct lane_bufs {
    unsigned char *px, *split, *pred;
    void *scratch;
    struct zip_lane zl;
};

/* Encodes chunk c: its rows made by src into px, packed, predicted and
 * deflated, or packed and stored. Returns 0, a fill's value or
 * EXROUT_NO_MEMORY. */
static int compress_one(struct compress *cp, uint32_t c, struct lane_bufs *lb)
{
    const struct exrout_image *im = cp->im;
    unsigned ch = im->alpha ? 4 : 3;
    size_t rowbytes = (size_t)im->width * ch * (im->bits / 8);
    uint32_t y = c * cp->lines, n = im->height - y < cp->lines ? im->height - y : cp->lines;
    int f = cp->src->fill(cp->src->ctx, y, n, lb->px, rowbytes, lb->scratch);
    if (f) return f;
    size_t bytes = rowbytes * n;
    pack_rows(lb->px, rowbytes, im->width, n, ch, im->bits, true, lb->split, bytes / 2);
    predict(lb->split, bytes, lb->pred);
    size_t len = 0;
    struct chunk *ck = &cp->chunks[c];
    if (zip_deflate(&lb->zl, lb->pred, bytes, lb->split, bytes - 1, &len) == 0) {
        if (!(ck->data = mem_alloc(len))) return EXROUT_NO_MEMORY;
        memcpy(ck->data, lb->split, len);
    } else {
        /* stored: the stream would not be shorter (noise, tiny chunks) */
        if (!(ck->data = mem_alloc(bytes))) return EXROUT_NO_MEMORY;
        pack_rows(lb->px, rowbytes, im->width, n, ch, im->bits, false, ck->data, 0);
        len = bytes;
    }
    ck->len = len;
    return 0;
}

static void lane_free(struct lane_bufs *lb)
{
    mem_free(lb->px);
    mem_free(lb->split);
    mem_free(lb->pred);
    mem_free(lb->zl.level_buf);
    mem_free(lb->scratch);
    memset(lb, 0, sizeof *lb);
}

/* Chunk c's bytes kept, or (past cp->keep) only its length: a stream's
 * first pass (exrout_stream_open). */
static void chunk_kept(struct compress *cp, uint32_t c)
{
    if (cp->keep == SIZE_MAX) return;
    size_t n = (size_t)cp->chunks[c].len;
    if (!atomic_load_explicit(&cp->dropped, memory_order_relaxed) &&
        atomic_fetch_add(&cp->kept, n) + n > cp->keep)
        atomic_store(&cp->dropped, 1);
    if (atomic_load_explicit(&cp->dropped, memory_order_relaxed)) {
        mem_free(cp->chunks[c].data);
        cp->chunks[c].data = NULL;
    }
}

/* A task of the pool: one lane, with its own ISA-L stream and a chunk's
 * buffers. */
static void compress_lane(void *arg, unsigned lane)
{
    (void)lane;
    struct compress *cp = arg;
    const struct exrout_image *im = cp->im;
    size_t band = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bits / 8) * cp->lines;
    size_t sb = cp->src->scratch_bytes;
    struct lane_bufs lb;
    memset(&lb, 0, sizeof lb);
    for (;;) {
        if (atomic_load_explicit(&cp->failed, memory_order_relaxed)) break;
        uint32_t c = atomic_fetch_add_explicit(&cp->next, 1, memory_order_relaxed);
        if (c >= cp->nchunks) break;
        if (!lb.px && (!(lb.px = mem_alloc(band)) || !(lb.split = mem_alloc(band)) ||
                       !(lb.pred = mem_alloc(band)) ||
                       !(lb.zl.level_buf = mem_alloc(ISAL_DEF_LVL1_DEFAULT)) ||
                       (sb && !(lb.scratch = mem_alloc(sb * cp->lines))))) {
            compress_fail(cp, EXROUT_NO_MEMORY);
            break;
        }
        int rc = compress_one(cp, c, &lb);
        if (rc) {
            compress_fail(cp, rc);
            break;
        }
        chunk_kept(cp, c);
    }
    lane_free(&lb);
}

/* Every chunk compressed, by up to im->threads lanes of im->pool (the
 * calling thread's included), their bytes kept while they take at most
 * keep (SIZE_MAX: all; *dropped, if not NULL, says whether some were not).
 * Returns 0 or the first failure. */
static int compress_chunks(const struct exrout_image *im, const struct exrout_rows *src,
                           uint32_t lines, struct chunk *chunks, uint32_t nchunks, size_t keep,
                           bool *dropped)
{
    struct compress cp = {im, src, lines, nchunks, chunks, 0, 0, 0, keep, 0, 0};
    atomic_init(&cp.next, 0);
    atomic_init(&cp.failed, 0);
    atomic_init(&cp.kept, 0);
    atomic_init(&cp.dropped, 0);
    unsigned lanes = im->threads < 1 ? 1 : im->threads;
    if (lanes > nchunks) lanes = nchunks;
    pool_for(im->pool, lanes, lanes, compress_lane, &cp);
    if (dropped) *dropped = atomic_load(&cp.dropped);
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

/* The file's one part and its header: the windows, ZIP, the channels. */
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
    struct sink sk = {NULL, 0, 0, 0, SIZE_MAX, 0};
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
    int fill_rc = 0;
    if (r == EXR_ERR_SUCCESS && nchunks) {
        fill_rc = compress_chunks(im, src, (uint32_t)lines, chunks, nchunks, SIZE_MAX, NULL);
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

/* ---- the file, a piece at a time (exr.h, STREAMED) ----
 *
 * The library writes the header, each chunk, and at exr_finish the offset
 * table after the header. A first pass compresses every chunk on the lanes
 * (the chunks' bytes kept within keep, else only their lengths); the
 * library is then given each chunk in order, with a stand-in of the same
 * length where the bytes were not kept, into a sink that keeps the bytes
 * before the first chunk (the header and the table) and counts the rest.
 * The chunks follow as OpenEXR lays out a single-part scanline file: each
 * its first line (int32), its size (int32), its bytes, compressed again
 * one at a time on the calling thread. */
struct exrout_stream {
    struct exrout_image im;
    struct exrout_rows src;
    uint32_t lines, nchunks;
    struct chunk *chunks; /* kept bytes (or NULL) and every chunk's length */
    bool dropped;         /* the chunks' bytes were not kept */
    char *prefix;         /* the file (kept), or its header and offset table */
    size_t prefix_len, total;
    bool prefix_out;
    uint32_t cur;         /* the next chunk to write (dropped) */
    struct compress again; /* compress_one's context for the second pass */
    struct lane_bufs lb;
};

void exrout_stream_close(struct exrout_stream *s)
{
    if (!s) return;
    for (uint32_t c = 0; s->chunks && c < s->nchunks; c++) mem_free(s->chunks[c].data);
    mem_free(s->chunks);
    mem_free(s->prefix);
    lane_free(&s->lb);
    mem_free(s);
}

int exrout_stream_open(const struct exrout_image *im, const struct exrout_rows *src, size_t keep,
                       struct exrout_stream **out)
{
    *out = NULL;
    if (!im || !src || !src->fill || im->width < 1 || im->height < 1 ||
        (im->bits != 16 && im->bits != 32) || im->x0 > INT32_MAX - im->width ||
        im->y0 > INT32_MAX - im->height)
        return EXROUT_NO_MEMORY;
    if (!exrout_available()) return EXROUT_NO_LIBRARY;
    struct exrout_stream *s = mem_calloc(1, sizeof *s);
    if (!s) return EXROUT_NO_MEMORY;
    s->im = *im;
    s->src = *src;
    struct sink sk = {NULL, 0, 0, 0, SIZE_MAX, 0};
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = quiet;
    init.alloc_fn = mem_alloc;
    init.free_fn = mem_free;
    init.user_data = &sk;
    init.write_fn = sink_write;
    exr_context_t ctxt = NULL;
    int part = 0;
    exr_result_t r = lib.exr_start_write(&ctxt, "phongd.exr", EXR_WRITE_FILE_DIRECTLY, &init);
    if (r == EXR_ERR_SUCCESS) r = write_header(ctxt, &s->im, &part);
    int32_t lines = 16;
    if (r == EXR_ERR_SUCCESS) r = lib.exr_get_scanlines_per_chunk(ctxt, part, &lines);
    if (r == EXR_ERR_SUCCESS && lines < 1) r = EXR_ERR_INVALID_ARGUMENT;
    size_t header = sk.len;
    s->lines = (uint32_t)lines;
    s->nchunks = r == EXR_ERR_SUCCESS ? (im->height + s->lines - 1) / s->lines : 0;
    s->chunks = s->nchunks ? mem_calloc(s->nchunks, sizeof *s->chunks) : NULL;
    if (s->nchunks && !s->chunks) {
        r = EXR_ERR_OUT_OF_MEMORY;
        s->nchunks = 0;
    }
    int fill_rc = 0;
    if (r == EXR_ERR_SUCCESS) {
        fill_rc = compress_chunks(&s->im, &s->src, s->lines, s->chunks, s->nchunks, keep, &s->dropped);
        if (fill_rc) r = EXR_ERR_UNKNOWN;
    }
    /* the chunks not kept: a stand-in of the longest one's size, never
     * read (the sink keeps nothing past the offset table) */
    void *stand_in = NULL;
    if (r == EXR_ERR_SUCCESS && s->dropped) {
        uint64_t longest = 1;
        for (uint32_t c = 0; c < s->nchunks; c++)
            if (s->chunks[c].len > longest) longest = s->chunks[c].len;
        for (uint32_t c = 0; c < s->nchunks; c++) {
            mem_free(s->chunks[c].data);
            s->chunks[c].data = NULL;
        }
        sk.limit = header + (size_t)8 * s->nchunks;
        if (!(stand_in = mem_calloc(1, (size_t)longest))) r = EXR_ERR_OUT_OF_MEMORY;
    }
    for (uint32_t c = 0; c < s->nchunks && r == EXR_ERR_SUCCESS; c++)
        r = lib.exr_write_scanline_chunk(ctxt, part, (int)(im->y0 + c * s->lines),
                                         s->chunks[c].data ? s->chunks[c].data : stand_in,
                                         s->chunks[c].len);
    mem_free(stand_in);
    if (ctxt) {
        exr_result_t f = lib.exr_finish(&ctxt);
        if (r == EXR_ERR_SUCCESS) r = f;
    }
    if (!s->dropped)
        for (uint32_t c = 0; c < s->nchunks; c++) {
            mem_free(s->chunks[c].data); /* in the file now */
            s->chunks[c].data = NULL;
        }
    s->prefix = sk.data;
    s->prefix_len = sk.len;
    s->total = sk.total;
    /* the table right after the header, every byte before the first chunk
     * written: what the chunks written after it assume */
    if (r == EXR_ERR_SUCCESS && !sk.oom && s->dropped && sk.len != sk.limit) r = EXR_ERR_UNKNOWN;
    if (r != EXR_ERR_SUCCESS || sk.oom) {
        exrout_stream_close(s);
        return fill_rc ? fill_rc : EXROUT_NO_MEMORY;
    }
    s->again = (struct compress){&s->im, &s->src, s->lines, s->nchunks, s->chunks, 0, 0, 0, SIZE_MAX, 0, 0};
    *out = s;
    return EXROUT_OK;
}

size_t exrout_stream_length(const struct exrout_stream *s)
{
    return s->total;
}

bool exrout_stream_kept(const struct exrout_stream *s)
{
    return !s->dropped;
}

size_t exrout_stream_memory(const struct exrout_stream *s)
{
    size_t n = sizeof *s + s->nchunks * sizeof *s->chunks + (s->prefix_out ? 0 : s->prefix_len);
    if (s->dropped && s->cur < s->nchunks) {
        /* a chunk's buffers, whether or not one is under way */
        const struct exrout_image *im = &s->im;
        size_t band = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bits / 8) * s->lines;
        n += 4 * band + ISAL_DEF_LVL1_DEFAULT + s->src.scratch_bytes * s->lines;
    }
    return n;
}

static void put_le32(unsigned char *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> 8 * i);
}

int exrout_stream_next(struct exrout_stream *s, struct body *out, size_t want)
{
    size_t start = out->len;
    if (!s->prefix_out) {
        if (body_append(out, s->prefix, s->prefix_len) != BODY_OK) return EXROUT_NO_MEMORY;
        s->prefix_out = true;
        mem_free(s->prefix);
        s->prefix = NULL;
    }
    while (s->dropped && s->cur < s->nchunks && out->len - start < want) {
        const struct exrout_image *im = &s->im;
        uint32_t c = s->cur;
        if (!s->lb.px) {
            size_t band = (size_t)im->width * (im->alpha ? 4 : 3) * (im->bits / 8) * s->lines;
            size_t sb = s->src.scratch_bytes;
            if (!(s->lb.px = mem_alloc(band)) || !(s->lb.split = mem_alloc(band)) ||
                !(s->lb.pred = mem_alloc(band)) || !(s->lb.zl.level_buf = mem_alloc(ISAL_DEF_LVL1_DEFAULT)) ||
                (sb && !(s->lb.scratch = mem_alloc(sb * s->lines))))
                return EXROUT_NO_MEMORY;
        }
        uint64_t len = s->chunks[c].len;
        int rc = compress_one(&s->again, c, &s->lb);
        if (rc) return rc;
        struct chunk *ck = &s->chunks[c];
        /* the same rows compress to the same bytes: another length is a
         * bug, never sent as this file */
        unsigned char rec[8];
        put_le32(rec, (uint32_t)(int32_t)(im->y0 + c * s->lines));
        put_le32(rec + 4, (uint32_t)ck->len);
        rc = ck->len != len ? EXROUT_NO_MEMORY
             : body_append(out, rec, 8) != BODY_OK || body_append(out, ck->data, (size_t)ck->len) != BODY_OK
                 ? EXROUT_NO_MEMORY
                 : 0;
        mem_free(ck->data);
        ck->data = NULL;
        ck->len = len;
        if (rc) return rc;
        s->cur++;
    }
    if (s->dropped && s->cur >= s->nchunks && s->lb.px) lane_free(&s->lb);
    return 0;
}
