/* tiles.c -- `phongd tiles`: one large image rendered as regions through a
 * load balancer and stitched into one PNG (see tiles.h).
 *
 * A client of the service, not part of it: it reads the scene with scene.c
 * (so a bad scene is reported before any request is sent), talks HTTP with
 * libcurl's multi interface, and reads and writes PNG with libpng. It never
 * touches the server code.
 *
 * Exactness. The contract makes a region's pixels identical to the same
 * pixels of the full render, so stitching is a copy. Two things keep it
 * exact here: each tile's body is the user's own bytes with only the value of
 * "image.region" spliced in (re-printing the JSON could turn -0 into 0 or
 * reformat a number), and the tiles' rows are read with no libpng transform
 * (16-bit samples stay big-endian, as in the file, and are written back so).
 */
#include "tiles.h"

#include "scene.h"

#include <curl/curl.h>
#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <png.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define TILES_MAX_SCENE_BYTES (1024u * 1024u * 1024u) /* the scene file */
#define TILES_DEFAULT_TILE 512u
#define TILES_DEFAULT_PARALLEL 8u
#define TILES_DEFAULT_RETRIES 3u
#define TILES_DEFAULT_TIMEOUT 300u  /* seconds per request */
#define TILES_BACKOFF_MS 100.0      /* first retry delay, doubled each time */
#define TILES_BACKOFF_MAX_MS 2000.0
#define TILES_RETRY_AFTER_MAX_S 10.0 /* a server's Retry-After is honoured up to this */
#define TILES_RETRY_LINES 10         /* retries reported on stderr, at most */

/* ---- options ---------------------------------------------------------- */

struct tiles_opts {
    const char *scene_path; /* "-" = stdin */
    const char *url;        /* base URL or the full .../v1/render URL */
    const char *out_path;   /* "-" = stdout */
    unsigned tile;          /* tile edge in pixels */
    unsigned parallel;      /* requests in flight at most */
    unsigned retries;       /* extra attempts per tile */
    unsigned timeout;       /* seconds per request */
    int quiet;
};

static void tiles__usage(FILE *f)
{
    fputs("usage: phongd tiles SCENE.json --url http://HOST:PORT -o OUT.png\n"
          "                    [--tile N] [--parallel N] [--retries N] [--timeout SECONDS] [--quiet]\n"
          "Renders SCENE.json (its image.region, the whole image by default) as N x N\n"
          "regions through POST URL/v1/render, PARALLEL requests at a time, each failed\n"
          "tile retried up to RETRIES times, and stitches them into OUT.png (\"-\" =\n"
          "stdout). Defaults: --tile 512 --parallel 8 --retries 3 --timeout 300.\n",
          f);
}

/* A decimal integer in [lo, hi]; returns 0, or -1 if s is not one. */
static int tiles__uint(const char *s, unsigned lo, unsigned hi, unsigned *out)
{
    char *end;
    if (!s || *s < '0' || *s > '9') return -1;
    errno = 0;
    unsigned long v = strtoul(s, &end, 10);
    if (errno || *end || v < lo || v > hi) return -1;
    *out = (unsigned)v;
    return 0;
}

/* Returns 0, 1 for --help, -1 on a usage error (already printed). */
static int tiles__parse_args(int argc, char **argv, struct tiles_opts *o)
{
    o->scene_path = o->url = o->out_path = NULL;
    o->tile = TILES_DEFAULT_TILE;
    o->parallel = TILES_DEFAULT_PARALLEL;
    o->retries = TILES_DEFAULT_RETRIES;
    o->timeout = TILES_DEFAULT_TIMEOUT;
    o->quiet = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        unsigned *num = NULL;
        unsigned lo = 1, hi = 0;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) return 1;
        if (!strcmp(a, "--quiet") || !strcmp(a, "-q")) { o->quiet = 1; continue; }
        if (!strcmp(a, "--url")) {
            if (!v) goto missing;
            o->url = v; i++; continue;
        }
        if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            if (!v) goto missing;
            o->out_path = v; i++; continue;
        }
        if (!strcmp(a, "--tile")) { num = &o->tile; hi = 1u << 20; }
        else if (!strcmp(a, "--parallel")) { num = &o->parallel; hi = 1024; }
        else if (!strcmp(a, "--retries")) { num = &o->retries; lo = 0; hi = 100; }
        else if (!strcmp(a, "--timeout")) { num = &o->timeout; hi = 86400; }
        if (num) {
            if (!v) goto missing;
            if (tiles__uint(v, lo, hi, num) != 0) {
                fprintf(stderr, "phongd tiles: %s wants an integer in [%u, %u], got \"%s\"\n", a, lo,
                        hi, v);
                return -1;
            }
            i++;
            continue;
        }
        if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "phongd tiles: unknown option \"%s\"\n", a);
            return -1;
        }
        if (o->scene_path) {
            fprintf(stderr, "phongd tiles: one scene only (got \"%s\" and \"%s\")\n", o->scene_path, a);
            return -1;
        }
        o->scene_path = a;
        continue;
    missing:
        fprintf(stderr, "phongd tiles: %s needs a value\n", a);
        return -1;
    }
    if (!o->scene_path || !o->url || !o->out_path) {
        fprintf(stderr, "phongd tiles: SCENE.json, --url and -o are required\n");
        return -1;
    }
    return 0;
}

/* ---- the scene file --------------------------------------------------- */

/* Reads the whole file (or stdin) into a malloc.d buffer. Returns 0, or -1
 * with the reason printed. */
static int tiles__read_file(const char *path, char **data, size_t *len)
{
    FILE *f = strcmp(path, "-") ? fopen(path, "rb") : stdin;
    if (!f) {
        fprintf(stderr, "phongd tiles: %s: %s\n", path, strerror(errno));
        return -1;
    }
    size_t cap = 65536, n = 0;
    char *buf = malloc(cap);
    int rc = -1;
    while (buf) {
        if (n == cap) {
            if (cap >= TILES_MAX_SCENE_BYTES) {
                fprintf(stderr, "phongd tiles: %s: larger than %u bytes\n", path,
                        TILES_MAX_SCENE_BYTES);
                break;
            }
            char *nb = realloc(buf, cap * 2);
            if (!nb) break;
            buf = nb;
            cap *= 2;
        }
        size_t got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (got == 0) {
            if (ferror(f)) fprintf(stderr, "phongd tiles: %s: read error\n", path);
            else rc = 0;
            break;
        }
    }
    if (!buf) fprintf(stderr, "phongd tiles: out of memory reading %s\n", path);
    if (f != stdin) fclose(f);
    if (rc != 0) {
        free(buf);
        return -1;
    }
    *data = buf;
    *len = n;
    return 0;
}

/* ---- splicing "image.region" into the user's JSON --------------------- */
/* The text was accepted by scene_parse(), so it is one valid JSON object
 * without duplicate keys; these scanners rely on that and only find spans. */

static const char *tiles__ws(const char *p, const char *end)
{
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) p++;
    return p;
}

/* p at '"': the position after the closing quote. */
static const char *tiles__skip_string(const char *p, const char *end)
{
    for (p++; p < end; p++) {
        if (*p == '\\') p++;
        else if (*p == '"') return p + 1;
    }
    return end;
}

/* p at a value: the position after it. */
static const char *tiles__skip_value(const char *p, const char *end)
{
    if (p >= end) return end;
    if (*p == '"') return tiles__skip_string(p, end);
    if (*p == '{' || *p == '[') {
        int depth = 0;
        while (p < end) {
            if (*p == '"') { p = tiles__skip_string(p, end); continue; }
            if (*p == '{' || *p == '[') depth++;
            else if (*p == '}' || *p == ']') {
                if (--depth == 0) return p + 1;
            }
            p++;
        }
        return end;
    }
    while (p < end && *p != ',' && *p != '}' && *p != ']' && *p != ' ' && *p != '\t' &&
           *p != '\n' && *p != '\r')
        p++;
    return p;
}

static int tiles__hex(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Whether the JSON string at [p, q) (quotes included) decodes to the ASCII
 * name: "im\u0061ge" is "image" to the daemon, so it is to us. */
static int tiles__key_is(const char *p, const char *q, const char *name)
{
    const char *s = p + 1, *e = q - 1;
    while (s < e) {
        int c = (unsigned char)*s++;
        if (c == '\\') {
            if (s >= e) return 0;
            char esc = *s++;
            switch (esc) {
            case '"': c = '"'; break;
            case '\\': c = '\\'; break;
            case '/': c = '/'; break;
            case 'b': c = '\b'; break;
            case 'f': c = '\f'; break;
            case 'n': c = '\n'; break;
            case 'r': c = '\r'; break;
            case 't': c = '\t'; break;
            case 'u': {
                if (e - s < 4) return 0;
                int v = 0;
                for (int k = 0; k < 4; k++) {
                    int h = tiles__hex(s[k]);
                    if (h < 0) return 0;
                    v = v * 16 + h;
                }
                s += 4;
                if (v == 0 || v > 0x7f) return 0; /* the names we look for are ASCII */
                c = v;
                break;
            }
            default: return 0;
            }
        }
        if (*name == '\0' || c != (unsigned char)*name) return 0;
        name++;
    }
    return *name == '\0';
}

/* obj at '{'. Finds the member called name: *val and *val_end span its value.
 * Returns 1 if found, 0 if not; *empty tells whether the object has no member. */
static int tiles__member(const char *obj, const char *end, const char *name, const char **val,
                         const char **val_end, int *empty)
{
    const char *p = tiles__ws(obj + 1, end);
    *empty = p < end && *p == '}';
    while (p < end && *p == '"') {
        const char *k = p;
        const char *ke = tiles__skip_string(p, end);
        p = tiles__ws(ke, end);
        if (p < end && *p == ':') p++;
        p = tiles__ws(p, end);
        const char *ve = tiles__skip_value(p, end);
        if (tiles__key_is(k, ke, name)) {
            *val = p;
            *val_end = ve;
            return 1;
        }
        p = tiles__ws(ve, end);
        if (p < end && *p == ',') p = tiles__ws(p + 1, end);
    }
    return 0;
}

/* Where the region goes: the text is prefix [0, cut) + insert + rest [resume, len).
 * Computed once per scene; the tiles differ only in the numbers. */
struct tiles_splice {
    size_t cut, resume;
    const char *open, *close; /* text around "[x,y,w,h]" in the insertion */
};

static int tiles__plan_splice(const char *text, size_t len, struct tiles_splice *sp)
{
    const char *end = text + len;
    const char *top = tiles__ws(text, end);
    const char *img, *img_end, *reg, *reg_end;
    int top_empty, img_empty;
    if (top >= end || *top != '{') return -1;
    if (tiles__member(top, end, "image", &img, &img_end, &top_empty) && img < end && *img == '{') {
        if (tiles__member(img, end, "region", &reg, &reg_end, &img_empty)) {
            sp->cut = (size_t)(reg - text);
            sp->resume = (size_t)(reg_end - text);
            sp->open = "";
            sp->close = "";
        } else {
            sp->cut = sp->resume = (size_t)(img + 1 - text);
            sp->open = "\"region\":";
            sp->close = img_empty ? "" : ",";
        }
        return 0;
    }
    sp->cut = sp->resume = (size_t)(top + 1 - text);
    sp->open = "\"image\":{\"region\":";
    sp->close = top_empty ? "}" : "},";
    return 0;
}

/* A malloc.d body for one tile. Returns NULL when out of memory. */
static char *tiles__body(const char *text, size_t len, const struct tiles_splice *sp, uint32_t x,
                         uint32_t y, uint32_t w, uint32_t h, size_t *out_len)
{
    char mid[160];
    int m = snprintf(mid, sizeof mid, "%s[%" PRIu32 ",%" PRIu32 ",%" PRIu32 ",%" PRIu32 "]%s",
                     sp->open, x, y, w, h, sp->close);
    if (m < 0 || (size_t)m >= sizeof mid) return NULL;
    size_t n = sp->cut + (size_t)m + (len - sp->resume);
    char *b = malloc(n + 1);
    if (!b) return NULL;
    memcpy(b, text, sp->cut);
    memcpy(b + sp->cut, mid, (size_t)m);
    memcpy(b + sp->cut + (size_t)m, text + sp->resume, len - sp->resume);
    b[n] = '\0';
    *out_len = n;
    return b;
}

/* ---- the stitched image ---------------------------------------------- */

/* The colour-space chunks a tile carries, mirrored into the output so that
 * the stitched PNG says what a full render says. */
struct tiles_chunks {
    int have_srgb, srgb_intent;
    int have_gama;
    png_fixed_point gama;
    int have_chrm;
    png_fixed_point chrm[8];
};

struct tiles_canvas {
    uint32_t x0, y0, width, height; /* the region of the image being stitched */
    int bit_depth, channels;
    size_t pixel_bytes, stride;
    unsigned char *px;
    int have_chunks; /* chunks below were taken from the first decoded tile */
    struct tiles_chunks chunks;
};

static uint32_t tiles__be32(const unsigned char *p)
{
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | (uint32_t)p[3];
}

/* Lists sRGB, gAMA and cHRM as they appear in the file (libpng reports a
 * gAMA implied by sRGB as if present; the bytes do not lie). */
static void tiles__scan_chunks(const unsigned char *d, size_t len, struct tiles_chunks *c)
{
    memset(c, 0, sizeof *c);
    size_t off = 8;
    while (off + 12 <= len) {
        uint32_t n = tiles__be32(d + off);
        const unsigned char *type = d + off + 4, *data = d + off + 8;
        if (n > len - off - 12) break;
        if (!memcmp(type, "sRGB", 4) && n == 1) {
            c->have_srgb = 1;
            c->srgb_intent = data[0];
        } else if (!memcmp(type, "gAMA", 4) && n == 4) {
            c->have_gama = 1;
            c->gama = (png_fixed_point)tiles__be32(data);
        } else if (!memcmp(type, "cHRM", 4) && n == 32) {
            c->have_chrm = 1;
            for (int k = 0; k < 8; k++) c->chrm[k] = (png_fixed_point)tiles__be32(data + 4 * k);
        } else if (!memcmp(type, "IDAT", 4) || !memcmp(type, "IEND", 4)) {
            break; /* colour-space chunks come before the image data */
        }
        off += 12 + (size_t)n;
    }
}

struct tiles_pngerr {
    char msg[256];
};

static void tiles__png_error(png_structp png, png_const_charp msg)
{
    struct tiles_pngerr *e = png_get_error_ptr(png);
    if (e) snprintf(e->msg, sizeof e->msg, "%s", msg);
    png_longjmp(png, 1);
}

static void tiles__png_warning(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

static png_voidp tiles__png_malloc(png_structp png, png_alloc_size_t n)
{
    (void)png;
    return malloc(n);
}

static void tiles__png_free(png_structp png, png_voidp p)
{
    (void)png;
    free(p);
}

struct tiles_memsrc {
    const unsigned char *data;
    size_t len, off;
};

static void tiles__png_read(png_structp png, png_bytep out, size_t n)
{
    struct tiles_memsrc *m = png_get_io_ptr(png);
    if (n > m->len - m->off) png_error(png, "truncated PNG");
    memcpy(out, m->data + m->off, n);
    m->off += n;
}

/* How a decoded tile failed: RETRY (a damaged answer; another attempt may
 * do), FATAL (the replicas disagree about the format, or out of memory). */
enum tiles_decode { TILES_DECODED, TILES_DECODE_RETRY, TILES_DECODE_FATAL };

/* Decodes one tile's PNG straight into its place in the canvas. Checks its
 * size, depth and channels, and that its colour-space chunks are those of
 * the first tile. err receives a sentence on failure. */
static enum tiles_decode tiles__decode(struct tiles_canvas *cv, uint32_t x, uint32_t y, uint32_t w,
                                       uint32_t h, const unsigned char *data, size_t len,
                                       char *err, size_t errsz)
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (len < 8 || memcmp(data, sig, 8)) {
        snprintf(err, errsz, "the answer is not a PNG (%zu bytes)", len);
        return TILES_DECODE_RETRY;
    }
    struct tiles_chunks chunks;
    tiles__scan_chunks(data, len, &chunks);
    if (cv->have_chunks && memcmp(&chunks, &cv->chunks, sizeof chunks)) {
        snprintf(err, errsz, "its colour-space chunks (sRGB %d, gAMA %d, cHRM %d) differ from the "
                             "first tile's (sRGB %d, gAMA %d, cHRM %d): do the replicas run "
                             "different versions?",
                 chunks.have_srgb, chunks.have_gama, chunks.have_chrm, cv->chunks.have_srgb,
                 cv->chunks.have_gama, cv->chunks.have_chrm);
        return TILES_DECODE_FATAL;
    }
    png_bytep *rows = calloc(h, sizeof *rows);
    if (!rows) {
        snprintf(err, errsz, "out of memory");
        return TILES_DECODE_FATAL;
    }
    for (uint32_t i = 0; i < h; i++)
        rows[i] = cv->px + (size_t)(y - cv->y0 + i) * cv->stride + (size_t)(x - cv->x0) * cv->pixel_bytes;

    struct tiles_pngerr pe = {""};
    struct tiles_memsrc src = {data, len, 0};
    enum tiles_decode rc = TILES_DECODE_RETRY;
    png_structp png = png_create_read_struct_2(PNG_LIBPNG_VER_STRING, &pe, tiles__png_error,
                                               tiles__png_warning, NULL, tiles__png_malloc,
                                               tiles__png_free);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!info) {
        png_destroy_read_struct(png ? &png : NULL, NULL, NULL);
        free(rows);
        snprintf(err, errsz, "out of memory");
        return TILES_DECODE_FATAL;
    }
    if (setjmp(png_jmpbuf(png))) {
        snprintf(err, errsz, "bad PNG: %s", pe.msg);
        png_destroy_read_struct(&png, &info, NULL);
        free(rows);
        return TILES_DECODE_RETRY;
    }
    png_set_read_fn(png, &src, tiles__png_read);
    png_set_user_limits(png, 0x7fffffffL, 0x7fffffffL);
    png_read_info(png, info);
    png_uint_32 pw, ph;
    int depth, ctype, interlace;
    png_get_IHDR(png, info, &pw, &ph, &depth, &ctype, &interlace, NULL, NULL);
    int want_ctype = cv->channels == 4 ? PNG_COLOR_TYPE_RGB_ALPHA : PNG_COLOR_TYPE_RGB;
    if (pw != w || ph != h || depth != cv->bit_depth || ctype != want_ctype) {
        snprintf(err, errsz,
                 "the PNG is %" PRIu32 "x%" PRIu32 ", %d bit, colour type %d; expected %" PRIu32
                 "x%" PRIu32 ", %d bit, colour type %d",
                 (uint32_t)pw, (uint32_t)ph, depth, ctype, w, h, cv->bit_depth, want_ctype);
        rc = TILES_DECODE_FATAL;
    } else {
        if (interlace != PNG_INTERLACE_NONE) (void)png_set_interlace_handling(png);
        png_read_update_info(png, info);
        if (png_get_rowbytes(png, info) != (size_t)w * cv->pixel_bytes) {
            snprintf(err, errsz, "unexpected row size %zu", (size_t)png_get_rowbytes(png, info));
            rc = TILES_DECODE_FATAL;
        } else {
            png_read_image(png, rows);
            png_read_end(png, NULL);
            rc = TILES_DECODED;
            if (!cv->have_chunks) {
                cv->chunks = chunks;
                cv->have_chunks = 1;
            }
        }
    }
    png_destroy_read_struct(&png, &info, NULL);
    free(rows);
    return rc;
}

/* Writes the canvas as one PNG with the tiles' depth, channels and chunks.
 * Returns 0, or -1 with err filled (the file is then not left behind). */
static int tiles__write(const struct tiles_canvas *cv, FILE *f, char *err, size_t errsz)
{
    png_bytep *rows = calloc(cv->height, sizeof *rows);
    if (!rows) {
        snprintf(err, errsz, "out of memory");
        return -1;
    }
    for (uint32_t i = 0; i < cv->height; i++) rows[i] = cv->px + (size_t)i * cv->stride;
    struct tiles_pngerr pe = {""};
    png_structp png = png_create_write_struct_2(PNG_LIBPNG_VER_STRING, &pe, tiles__png_error,
                                                tiles__png_warning, NULL, tiles__png_malloc,
                                                tiles__png_free);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!info) {
        png_destroy_write_struct(png ? &png : NULL, NULL);
        free(rows);
        snprintf(err, errsz, "out of memory");
        return -1;
    }
    if (setjmp(png_jmpbuf(png))) {
        snprintf(err, errsz, "writing the PNG: %s", pe.msg);
        png_destroy_write_struct(&png, &info);
        free(rows);
        return -1;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, cv->width, cv->height, cv->bit_depth,
                 cv->channels == 4 ? PNG_COLOR_TYPE_RGB_ALPHA : PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    const struct tiles_chunks *c = &cv->chunks;
    if (c->have_srgb) png_set_sRGB(png, info, c->srgb_intent);
    if (c->have_gama) png_set_gAMA_fixed(png, info, c->gama);
    if (c->have_chrm)
        png_set_cHRM_fixed(png, info, c->chrm[0], c->chrm[1], c->chrm[2], c->chrm[3], c->chrm[4],
                           c->chrm[5], c->chrm[6], c->chrm[7]);
    /* zlib's best trade-off in the daemon's measurement (src/output/pngout.c, which
     * now deflates with ISA-L): 8-bit NONE at level 4, 16-bit UP at level 1.
     * A stitched file is written once, so its size matters more than here. */
    png_set_compression_level(png, cv->bit_depth == 16 ? 1 : 4);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, cv->bit_depth == 16 ? PNG_FILTER_UP : PNG_FILTER_NONE);
    png_write_info(png, info);
    png_write_image(png, rows);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    free(rows);
    if (fflush(f) != 0 || ferror(f)) {
        snprintf(err, errsz, "writing the PNG: %s", strerror(errno));
        return -1;
    }
    return 0;
}

/* ---- the transfers ---------------------------------------------------- */

enum tiles_state { TILE_PENDING, TILE_RUNNING, TILE_DONE };

struct tiles_resp {
    unsigned char *data;
    size_t len, cap, limit;
    int too_large;
};

struct tile {
    uint32_t x, y, w, h;
    enum tiles_state state;
    unsigned attempts;
    double not_before; /* monotonic seconds: a retry waits for this */
    CURL *easy;
    char *body;
    size_t body_len;
    struct tiles_resp resp;
    char errbuf[CURL_ERROR_SIZE];
};

struct tiles_run {
    const struct tiles_opts *opts;
    char url[4096];
    const char *text;
    size_t text_len;
    struct tiles_splice splice;
    struct curl_slist *headers;
    CURLM *multi;
    struct tile *tiles;
    size_t ntiles, done, running;
    unsigned retried;
    struct tiles_canvas cv;
};

static double tiles__now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static size_t tiles__on_data(char *ptr, size_t size, size_t nmemb, void *userdata)
{
    struct tiles_resp *r = userdata;
    size_t n = size * nmemb;
    if (n > r->limit - r->len) {
        r->too_large = 1;
        return 0; /* aborts the transfer: CURLE_WRITE_ERROR */
    }
    if (r->len + n > r->cap) {
        size_t cap = r->cap ? r->cap : 65536;
        while (cap < r->len + n) cap *= 2;
        if (cap > r->limit) cap = r->limit;
        unsigned char *nd = realloc(r->data, cap);
        if (!nd) return 0;
        r->data = nd;
        r->cap = cap;
    }
    memcpy(r->data + r->len, ptr, n);
    r->len += n;
    return n;
}

static void tiles__release(struct tile *t)
{
    free(t->body);
    t->body = NULL;
    free(t->resp.data);
    memset(&t->resp, 0, sizeof t->resp);
    if (t->easy) curl_easy_cleanup(t->easy);
    t->easy = NULL;
}

/* Starts one attempt of tile t. Returns 0, or -1 when out of memory. */
static int tiles__start(struct tiles_run *run, struct tile *t)
{
    t->body = tiles__body(run->text, run->text_len, &run->splice, t->x, t->y, t->w, t->h,
                          &t->body_len);
    t->easy = t->body ? curl_easy_init() : NULL;
    if (!t->easy) {
        tiles__release(t);
        return -1;
    }
    /* The largest PNG libpng can make of the raw bytes (stored blocks) plus slack. */
    size_t raw = (size_t)t->w * t->h * run->cv.pixel_bytes + t->h;
    memset(&t->resp, 0, sizeof t->resp);
    t->resp.limit = raw + raw / 100 + (1u << 20);
    t->errbuf[0] = '\0';
    CURL *e = t->easy;
    curl_easy_setopt(e, CURLOPT_URL, run->url);
    curl_easy_setopt(e, CURLOPT_POST, 1L);
    curl_easy_setopt(e, CURLOPT_POSTFIELDS, t->body);
    curl_easy_setopt(e, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)t->body_len);
    curl_easy_setopt(e, CURLOPT_HTTPHEADER, run->headers);
    curl_easy_setopt(e, CURLOPT_WRITEFUNCTION, tiles__on_data);
    curl_easy_setopt(e, CURLOPT_WRITEDATA, &t->resp);
    curl_easy_setopt(e, CURLOPT_ERRORBUFFER, t->errbuf);
    curl_easy_setopt(e, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(e, CURLOPT_CONNECTTIMEOUT_MS, 10000L);
    curl_easy_setopt(e, CURLOPT_TIMEOUT_MS, (long)run->opts->timeout * 1000L);
    curl_easy_setopt(e, CURLOPT_USERAGENT, "phongd-tiles");
    curl_easy_setopt(e, CURLOPT_PRIVATE, (void *)t);
    if (curl_multi_add_handle(run->multi, e) != CURLM_OK) {
        tiles__release(t);
        return -1;
    }
    t->state = TILE_RUNNING;
    t->attempts++;
    run->running++;
    return 0;
}

/* Prints the server's answer (a problem+json body, usually) after a failure. */
static void tiles__print_answer(const struct tile *t)
{
    if (!t->resp.len) return;
    size_t n = t->resp.len < 2048 ? t->resp.len : 2048;
    fprintf(stderr, "phongd tiles: the answer was: %.*s%s\n", (int)n, (const char *)t->resp.data,
            n < t->resp.len ? "..." : "");
}

/* The server's Retry-After in seconds (0 when absent or a date). */
static double tiles__retry_after(CURL *e)
{
    struct curl_header *hd;
    if (curl_easy_header(e, "Retry-After", 0, CURLH_HEADER, -1, &hd) != CURLHE_OK) return 0;
    unsigned v;
    if (tiles__uint(hd->value, 0, 86400, &v) != 0) return 0;
    return v < TILES_RETRY_AFTER_MAX_S ? (double)v : TILES_RETRY_AFTER_MAX_S;
}

/* One finished attempt. Returns 0 (done, or scheduled again), or -1: give up. */
static int tiles__finish(struct tiles_run *run, struct tile *t, CURLcode cc)
{
    long status = 0;
    char why[512];
    int retry = 1;
    double after = 0;
    curl_multi_remove_handle(run->multi, t->easy);
    run->running--;
    curl_easy_getinfo(t->easy, CURLINFO_RESPONSE_CODE, &status);
    if (cc != CURLE_OK) {
        snprintf(why, sizeof why, "%s", t->resp.too_large ? "the answer is larger than any PNG of the tile"
                                        : t->errbuf[0] ? t->errbuf : curl_easy_strerror(cc));
        retry = cc != CURLE_URL_MALFORMAT && cc != CURLE_UNSUPPORTED_PROTOCOL && !t->resp.too_large;
    } else if (status == 200) {
        enum tiles_decode d = tiles__decode(&run->cv, t->x, t->y, t->w, t->h, t->resp.data,
                                            t->resp.len, why, sizeof why);
        if (d == TILES_DECODED) {
            tiles__release(t);
            t->state = TILE_DONE;
            run->done++;
            return 0;
        }
        retry = d == TILES_DECODE_RETRY;
    } else {
        snprintf(why, sizeof why, "HTTP %ld", status);
        /* Renders are pure, so any server-side failure may be retried; a
         * 4xx says the request itself is wrong and will stay so. */
        retry = status >= 500 || status == 408 || status == 429;
        after = tiles__retry_after(t->easy);
    }
    if (!retry || t->attempts > run->opts->retries) {
        fprintf(stderr, "phongd tiles: tile [%" PRIu32 ", %" PRIu32 ", %" PRIu32 ", %" PRIu32
                        "] failed after %u attempt%s: %s\n",
                t->x, t->y, t->w, t->h, t->attempts, t->attempts == 1 ? "" : "s", why);
        if (status != 200) tiles__print_answer(t);
        return -1;
    }
    double backoff = TILES_BACKOFF_MS * (double)(1u << (t->attempts - 1 < 10 ? t->attempts - 1 : 10));
    if (backoff > TILES_BACKOFF_MAX_MS) backoff = TILES_BACKOFF_MAX_MS;
    if (after * 1000.0 > backoff) backoff = after * 1000.0;
    if (!run->opts->quiet && run->retried < TILES_RETRY_LINES)
        fprintf(stderr, "phongd tiles: tile [%" PRIu32 ", %" PRIu32 ", %" PRIu32 ", %" PRIu32
                        "] attempt %u: %s; retrying in %.0f ms%s\n",
                t->x, t->y, t->w, t->h, t->attempts, why, backoff,
                run->retried + 1 == TILES_RETRY_LINES ? " (further retries not shown)" : "");
    tiles__release(t);
    t->state = TILE_PENDING;
    t->not_before = tiles__now() + backoff / 1000.0;
    run->retried++;
    return 0;
}

/* Runs every tile to completion. Returns 0, or -1 (reason printed). */
static int tiles__transfer(struct tiles_run *run)
{
    while (run->done < run->ntiles) {
        double now = tiles__now();
        /* First attempts in tile order, retries once due; --parallel at most. */
        for (size_t i = 0; i < run->ntiles && run->running < run->opts->parallel; i++) {
            struct tile *t = &run->tiles[i];
            if (t->state != TILE_PENDING || t->not_before > now) continue;
            if (tiles__start(run, t) != 0) {
                fprintf(stderr, "phongd tiles: out of memory starting a request\n");
                return -1;
            }
        }
        int still;
        CURLMcode mc = curl_multi_perform(run->multi, &still);
        if (mc != CURLM_OK) {
            fprintf(stderr, "phongd tiles: %s\n", curl_multi_strerror(mc));
            return -1;
        }
        CURLMsg *msg;
        int left;
        while ((msg = curl_multi_info_read(run->multi, &left))) {
            if (msg->msg != CURLMSG_DONE) continue;
            struct tile *t = NULL;
            CURLcode cc = msg->data.result;
            curl_easy_getinfo(msg->easy_handle, CURLINFO_PRIVATE, (char **)&t);
            if (tiles__finish(run, t, cc) != 0) return -1;
        }
        if (run->done == run->ntiles) break;
        /* Sleep until a transfer moves or the next retry is due (1 s at most). */
        double wake = -1;
        for (size_t i = 0; i < run->ntiles; i++) {
            const struct tile *t = &run->tiles[i];
            if (t->state == TILE_PENDING && (wake < 0 || t->not_before < wake)) wake = t->not_before;
        }
        int ms = 1000;
        if (wake >= 0 && run->running < run->opts->parallel) {
            double d = (wake - tiles__now()) * 1000.0;
            ms = d < 0 ? 0 : d > 1000 ? 1000 : (int)d + 1;
        }
        if (run->running == 0) {
            if (ms > 0) {
                struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
                nanosleep(&ts, NULL);
            }
            continue;
        }
        mc = curl_multi_poll(run->multi, NULL, 0, ms, NULL);
        if (mc != CURLM_OK) {
            fprintf(stderr, "phongd tiles: %s\n", curl_multi_strerror(mc));
            return -1;
        }
    }
    return 0;
}

/* ---- the command ------------------------------------------------------ */

/* The first tile's body read back: the splice must give a scene the daemon
 * takes, with exactly that region. Cheap insurance against a scanner bug. */
static int tiles__check_splice(struct tiles_run *run, const struct limits *lim)
{
    const struct tile *t = &run->tiles[0];
    size_t n;
    char *b = tiles__body(run->text, run->text_len, &run->splice, t->x, t->y, t->w, t->h, &n);
    if (!b) return -1;
    struct scene sc;
    struct problem pb = {0};
    int rc = scene_parse(b, n, SCENE_FOR_RENDER, lim, &sc, &pb);
    if (rc == 0) {
        const uint32_t *r = sc.core.image.region;
        rc = r[0] == t->x && r[1] == t->y && r[2] == t->w && r[3] == t->h ? 0 : -1;
        scene_free(&sc);
    }
    free(b);
    if (rc != 0) fprintf(stderr, "phongd tiles: internal error: the tile body does not carry its region\n");
    return rc;
}

static int tiles__open_out(const char *path, char *tmp, size_t tmpsz, FILE **f)
{
    if (!strcmp(path, "-")) {
        tmp[0] = '\0';
        *f = stdout;
        return 0;
    }
    int n = snprintf(tmp, tmpsz, "%s.tmp.%ld", path, (long)getpid());
    if (n < 0 || (size_t)n >= tmpsz) {
        fprintf(stderr, "phongd tiles: output path too long\n");
        return -1;
    }
    *f = fopen(tmp, "wb");
    if (!*f) {
        fprintf(stderr, "phongd tiles: %s: %s\n", tmp, strerror(errno));
        return -1;
    }
    return 0;
}

int tiles_main(int argc, char **argv)
{
    struct tiles_opts o;
    int a = tiles__parse_args(argc, argv, &o);
    if (a == 1) {
        tiles__usage(stdout);
        return 0;
    }
    if (a != 0) {
        tiles__usage(stderr);
        return 2;
    }

    struct tiles_run run;
    memset(&run, 0, sizeof run);
    run.opts = &o;
    size_t ul = strlen(o.url);
    while (ul > 0 && o.url[ul - 1] == '/') ul--;
    const char *suffix = "/v1/render";
    if (ul >= strlen(suffix) && !memcmp(o.url + ul - strlen(suffix), suffix, strlen(suffix))) suffix = "";
    int un = snprintf(run.url, sizeof run.url, "%.*s%s", (int)ul, o.url, suffix);
    if (un < 0 || (size_t)un >= sizeof run.url) {
        fprintf(stderr, "phongd tiles: URL too long\n");
        return 2;
    }

    char *text = NULL;
    size_t text_len = 0;
    if (tiles__read_file(o.scene_path, &text, &text_len) != 0) return 2;
    run.text = text;
    run.text_len = text_len;

    /* The client checks the scene as the daemon would, but with no pixel or
     * light limit of its own: those are the servers' to enforce (and a fleet
     * may be configured above the defaults). */
    struct limits lim = limits_default();
    lim.max_body = SIZE_MAX;
    lim.max_pixels = UINT64_C(1) << 36;
    lim.max_lights = SIZE_MAX / 2;
    struct scene sc;
    struct problem pb = {0};
    if (scene_parse(text, text_len, SCENE_FOR_RENDER, &lim, &sc, &pb) != 0) {
        size_t jl;
        char *js = problem_to_json(&pb, &jl);
        fprintf(stderr, "phongd tiles: %s is not a valid scene:\n%s\n", o.scene_path,
                js ? js : pb.detail);
        free(js);
        free(text);
        return 2;
    }
    const struct phong_image *im = &sc.core.image;
    struct tiles_canvas *cv = &run.cv;
    cv->x0 = im->region[0];
    cv->y0 = im->region[1];
    cv->width = im->region[2];
    cv->height = im->region[3];
    cv->bit_depth = (int)im->bit_depth;
    cv->channels = im->alpha ? 4 : 3;
    scene_free(&sc);
    cv->pixel_bytes = (size_t)cv->channels * (size_t)(cv->bit_depth / 8);
    cv->stride = (size_t)cv->width * cv->pixel_bytes;

    int rc = 1;
    FILE *out = NULL;
    char tmp[4096] = "";
    uint32_t across = (cv->width + o.tile - 1) / o.tile, down = (cv->height + o.tile - 1) / o.tile;
    run.ntiles = (size_t)across * down;
    run.tiles = calloc(run.ntiles, sizeof *run.tiles);
    cv->px = run.tiles && cv->stride <= SIZE_MAX / cv->height ? malloc(cv->stride * cv->height) : NULL;
    if (!cv->px) {
        fprintf(stderr, "phongd tiles: out of memory for a %" PRIu32 "x%" PRIu32 " image\n", cv->width,
                cv->height);
        goto done;
    }
    for (uint32_t j = 0; j < down; j++)
        for (uint32_t i = 0; i < across; i++) {
            struct tile *t = &run.tiles[(size_t)j * across + i];
            t->x = cv->x0 + i * o.tile;
            t->y = cv->y0 + j * o.tile;
            t->w = cv->width - i * o.tile < o.tile ? cv->width - i * o.tile : o.tile;
            t->h = cv->height - j * o.tile < o.tile ? cv->height - j * o.tile : o.tile;
            t->state = TILE_PENDING;
        }
    if (tiles__plan_splice(text, text_len, &run.splice) != 0 || tiles__check_splice(&run, &lim) != 0)
        goto done;

    if (curl_global_init(CURL_GLOBAL_DEFAULT) != CURLE_OK) {
        fprintf(stderr, "phongd tiles: libcurl failed to initialise\n");
        goto done;
    }
    double t0 = tiles__now();
    /* No "Expect: 100-continue" round trip: the bodies are small and a load
     * balancer buffers them anyway. */
    static const char *const hdrs[] = {"Content-Type: application/json",
                                       "Accept: image/png, application/problem+json", "Expect:"};
    int hdr_ok = 1;
    for (size_t i = 0; hdr_ok && i < sizeof hdrs / sizeof hdrs[0]; i++) {
        struct curl_slist *l = curl_slist_append(run.headers, hdrs[i]);
        if (l) run.headers = l;
        else hdr_ok = 0;
    }
    run.multi = hdr_ok ? curl_multi_init() : NULL;
    if (!run.multi) {
        fprintf(stderr, "phongd tiles: out of memory\n");
    } else {
        curl_multi_setopt(run.multi, CURLMOPT_MAX_TOTAL_CONNECTIONS, (long)o.parallel);
        curl_multi_setopt(run.multi, CURLMOPT_MAX_HOST_CONNECTIONS, (long)o.parallel);
        if (tiles__transfer(&run) == 0) {
            double t1 = tiles__now();
            char err[512];
            if (tiles__open_out(o.out_path, tmp, sizeof tmp, &out) == 0) {
                if (tiles__write(cv, out, err, sizeof err) != 0) {
                    fprintf(stderr, "phongd tiles: %s\n", err);
                } else if (out != stdout && fclose(out) != 0) {
                    out = NULL;
                    fprintf(stderr, "phongd tiles: %s: %s\n", tmp, strerror(errno));
                } else {
                    if (out != stdout) out = NULL;
                    if (tmp[0] && rename(tmp, o.out_path) != 0) {
                        fprintf(stderr, "phongd tiles: %s: %s\n", o.out_path, strerror(errno));
                    } else {
                        tmp[0] = '\0';
                        rc = 0;
                        if (!o.quiet)
                            fprintf(stderr,
                                    "phongd tiles: %" PRIu32 "x%" PRIu32 " as %zu tiles of up to %ux%u "
                                    "via %s: %zu requests, %u retried, %.2f s rendering, %.2f s "
                                    "writing %s\n",
                                    cv->width, cv->height, run.ntiles, o.tile, o.tile, run.url,
                                    run.ntiles + run.retried, run.retried, t1 - t0,
                                    tiles__now() - t1, o.out_path);
                    }
                }
            }
        }
    }
    for (size_t i = 0; i < run.ntiles; i++) {
        if (run.tiles[i].easy && run.multi) curl_multi_remove_handle(run.multi, run.tiles[i].easy);
        tiles__release(&run.tiles[i]);
    }
    if (run.multi) curl_multi_cleanup(run.multi);
    curl_slist_free_all(run.headers);
    curl_global_cleanup();
done:
    if (out && out != stdout) fclose(out);
    if (tmp[0]) unlink(tmp);
    free(cv->px);
    free(run.tiles);
    free(text);
    return rc;
}
