/* test_tiles.c -- the tile client's pieces that need no network: splicing
 * "image.region" into the user's own bytes, the PNG round trip through the
 * canvas (8/16 bit, alpha, sRGB chunk, offsets), and the command line.
 * Includes tools/tiles/tiles.c to reach its statics (h2o style); the network half is
 * tests/scale/scale.sh. */
#include "../../tools/tiles/tiles.c"

#include "../testhelp.h"

/* Splices region r into text and checks that scene_parse() reads exactly r
 * back, and that every byte of the original outside the splice survives. */
static void splice_case(const char *name, const char *text, uint32_t x, uint32_t y, uint32_t w,
                        uint32_t h)
{
    size_t len = strlen(text), n = 0;
    struct tiles_splice sp;
    int planned = tiles__plan_splice(text, len, &sp) == 0;
    checkf(planned, "%s: a splice is planned", name);
    if (!planned) return;
    char *b = tiles__body(text, len, &sp, x, y, w, h, &n);
    checkf(b != NULL, "%s: the body is built", name);
    if (!b) return;
    checkf(!memcmp(b, text, sp.cut) && !memcmp(b + n - (len - sp.resume), text + sp.resume, len - sp.resume),
           "%s: the bytes around the region are the user's own", name);
    struct limits lim = limits_default();
    struct scene sc;
    struct problem pb = {0};
    int rc = scene_parse(b, n, SCENE_FOR_RENDER, &lim, &sc, &pb);
    checkf(rc == 0, "%s: the spliced body is a valid scene (%s at '%s': %s)", name, b, pb.pointer,
           pb.detail);
    if (rc == 0) {
        const uint32_t *r = sc.core.image.region;
        checkf(r[0] == x && r[1] == y && r[2] == w && r[3] == h,
               "%s: the region read back is [%u, %u, %u, %u] (got [%u, %u, %u, %u])", name, x, y, w, h,
               r[0], r[1], r[2], r[3]);
        scene_free(&sc);
    }
    free(b);
}

static void test_splice(void)
{
    splice_case("no image member", "{\"sphere\": {}}", 10, 20, 30, 40);
    splice_case("no image member, whitespace", " \n{ \"sphere\" : { } } \n", 0, 0, 1, 1);
    splice_case("an empty image object", "{\"sphere\":{},\"image\":{}}", 5, 6, 7, 8);
    splice_case("image without region", "{\"image\": {\"width\": 10, \"height\": 8}, \"sphere\": {}}", 2,
                3, 4, 5);
    splice_case("image with a region", "{\"sphere\": {}, \"image\": {\"region\": [0, 0, 10, 8], "
                                        "\"width\": 10, \"height\": 8}}",
                9, 7, 1, 1);
    splice_case("region last, nested arrays before",
                "{\"lights\": [{\"type\": \"ambient\", \"color\": [0.1, 0.2, 0.3]}], \"sphere\": "
                "{\"center\": [1, 2, 3]}, \"image\": {\"background\": [0, 0, 0], \"width\": 64, "
                "\"height\": 48, \"region\":[1,2,3,4]}}",
                32, 16, 32, 32);
    splice_case("escaped member names",
                "{\"sphere\": {}, \"im\\u0061ge\": {\"width\": 10, \"height\": 8, \"re\\u0067ion\": "
                "[1, 1, 2, 2]}}",
                3, 3, 7, 5);
    splice_case("a string value that looks like a key",
                "{\"model\": {\"specular\": \"blinn-phong\"}, \"sphere\": {}, \"image\": {\"encoding\": "
                "\"srgb\", \"width\": 9, \"height\": 9}}",
                0, 8, 9, 1);

    /* -0 must reach the daemon as -0: re-printing the JSON would lose it. */
    const char *t = "{\"sphere\": {\"center\": [-0, 0.10000000000000001, 0]}}";
    struct tiles_splice sp;
    size_t n;
    tiles__plan_splice(t, strlen(t), &sp);
    char *b = tiles__body(t, strlen(t), &sp, 0, 0, 1, 1, &n);
    check(b && strstr(b, "[-0, 0.10000000000000001, 0]"), "numbers are passed on as written (-0 stays -0)");
    free(b);
}

/* A canvas of w x h with a pattern that tells every sample apart. */
static void fill(struct tiles_canvas *cv, uint32_t seed)
{
    size_t n = cv->stride * cv->height;
    for (size_t i = 0; i < n; i++) cv->px[i] = (unsigned char)(i * 131u + seed * 7u + (i >> 8));
}

static void canvas_init(struct tiles_canvas *cv, uint32_t x0, uint32_t y0, uint32_t w, uint32_t h,
                        int depth, int channels)
{
    memset(cv, 0, sizeof *cv);
    cv->x0 = x0;
    cv->y0 = y0;
    cv->width = w;
    cv->height = h;
    cv->bit_depth = depth;
    cv->channels = channels;
    cv->pixel_bytes = (size_t)channels * (size_t)(depth / 8);
    cv->stride = w * cv->pixel_bytes;
    cv->px = calloc(cv->stride, h);
}

/* Writes cv to memory (through a temporary file). */
static unsigned char *encode(const struct tiles_canvas *cv, size_t *len)
{
    FILE *f = tmpfile();
    char err[256];
    if (!f || tiles__write(cv, f, err, sizeof err) != 0) return NULL;
    long n = ftell(f);
    rewind(f);
    unsigned char *d = malloc((size_t)n);
    *len = fread(d, 1, (size_t)n, f);
    fclose(f);
    return d;
}

static void roundtrip(int depth, int channels, int srgb)
{
    /* A 7 x 5 tile placed at (3, 2) of a 12 x 9 canvas whose origin is (100, 50). */
    struct tiles_canvas tile, big;
    canvas_init(&tile, 103, 52, 7, 5, depth, channels);
    canvas_init(&big, 100, 50, 12, 9, depth, channels);
    /* a sentinel, not zeros: a decoder that clears or pads outside the tile shows */
    memset(big.px, 0xA5, big.stride * 9);
    fill(&tile, (uint32_t)(depth + channels));
    tile.chunks.have_srgb = srgb;
    size_t len = 0;
    unsigned char *png = encode(&tile, &len);
    checkf(png && len > 8, "%d bit, %d channels: the canvas is written as PNG", depth, channels);
    if (!png) return;
    char err[512] = "";
    enum tiles_decode d = tiles__decode(&big, 103, 52, 7, 5, png, len, err, sizeof err);
    checkf(d == TILES_DECODED, "%d bit, %d channels: the tile decodes (%s)", depth, channels, err);
    int same = 1, untouched = 1;
    for (uint32_t y = 0; y < 9; y++)
        for (uint32_t x = 0; x < 12; x++) {
            const unsigned char *p = big.px + y * big.stride + x * big.pixel_bytes;
            int inside = x >= 3 && x < 10 && y >= 2 && y < 7;
            if (inside) {
                const unsigned char *q = tile.px + (y - 2) * tile.stride + (x - 3) * tile.pixel_bytes;
                same &= !memcmp(p, q, big.pixel_bytes);
            } else {
                for (size_t k = 0; k < big.pixel_bytes; k++) untouched &= p[k] == 0xA5;
            }
        }
    checkf(same, "%d bit, %d channels: every sample lands in its place, byte for byte", depth, channels);
    checkf(untouched, "%d bit, %d channels: nothing outside the tile is written", depth, channels);
    checkf(big.have_chunks && big.chunks.have_srgb == srgb && !big.chunks.have_gama,
           "%d bit, %d channels: the sRGB chunk is %s, and no gAMA is invented", depth, channels,
           srgb ? "seen" : "absent");

    /* The same file read as a tile of another size, or cut short. */
    d = tiles__decode(&big, 103, 52, 6, 5, png, len, err, sizeof err);
    checkf(d == TILES_DECODE_FATAL, "%d bit: a PNG of the wrong size is refused (%s)", depth, err);
    d = tiles__decode(&big, 103, 52, 7, 5, png, len / 2, err, sizeof err);
    checkf(d == TILES_DECODE_RETRY, "%d bit: a truncated PNG is a retry (%s)", depth, err);
    d = tiles__decode(&big, 103, 52, 7, 5, (const unsigned char *)"{\"type\":", 8, err, sizeof err);
    checkf(d == TILES_DECODE_RETRY, "%d bit: a body that is not PNG is a retry (%s)", depth, err);

    /* Once the first tile set the chunks, a tile without them is refused. */
    tile.chunks.have_srgb = !srgb;
    free(png);
    png = encode(&tile, &len);
    d = tiles__decode(&big, 103, 52, 7, 5, png, len, err, sizeof err);
    checkf(d == TILES_DECODE_FATAL, "%d bit: tiles that disagree on sRGB are refused", depth);
    free(png);
    free(tile.px);
    free(big.px);
}

static int run_main(const char *a0, ...)
{
    char *argv[16];
    int argc = 0;
    va_list ap;
    va_start(ap, a0);
    for (const char *a = a0; a && argc < 15; a = va_arg(ap, const char *)) argv[argc++] = (char *)(uintptr_t)a;
    va_end(ap);
    argv[argc] = NULL;
    FILE *saved = stderr;
    stderr = fopen("/dev/null", "w");
    int rc = tiles_main(argc, argv);
    fclose(stderr);
    stderr = saved;
    return rc;
}

static void test_command_line(void)
{
    check(run_main("tiles", "s.json", "-o", "x.png", NULL) == 2, "no --url is a usage error (2)");
    check(run_main("tiles", "s.json", "--url", "http://h", NULL) == 2, "no -o is a usage error (2)");
    check(run_main("tiles", "s.json", "--url", "http://h", "-o", "x", "--tile", "0", NULL) == 2,
          "--tile 0 is a usage error (2)");
    check(run_main("tiles", "s.json", "--url", "http://h", "-o", "x", "--parallel", "x", NULL) == 2,
          "a non-numeric --parallel is a usage error (2)");
    check(run_main("tiles", "s.json", "--url", "http://h", "-o", "x", "--frobnicate", NULL) == 2,
          "an unknown option is a usage error (2)");
    check(run_main("tiles", "/nonexistent/scene.json", "--url", "http://h", "-o", "x", NULL) == 2,
          "an unreadable scene is exit 2");
}

int main(void)
{
    test_splice();
    roundtrip(8, 3, 1);
    roundtrip(8, 4, 0);
    roundtrip(16, 3, 0);
    roundtrip(16, 4, 1);
    test_command_line();
    return test_report("test_tiles");
}
