/* pngdiff -- the integration tests' PNG judge, with libpng.
 *
 *   pngdiff A.png            prints "width height bit_depth channels chunks..."
 *                            e.g. "64 32 8 3 IHDR sRGB IDAT IEND"; exit 0, or 2
 *                            if A is not a complete, valid PNG
 *   pngdiff A.png B.png      compares header and every sample; prints
 *                            "same" (exit 0) or the first difference (exit 1);
 *                            2 if either cannot be decoded
 *   pngdiff -p X Y A.png     prints the samples of pixel (X, Y), e.g. "255 0 0"
 *   pngdiff -r A.png         writes the header line, then every row's samples as
 *                            stored, to stdout: pipe it to sha256sum for a hash
 *                            of the pixels alone (tests/golden/)
 *
 * Decodes with transformations off: 16-bit samples are read as they are
 * stored (big endian) and printed as numbers.
 */
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct img {
    png_uint_32 w, h;
    int depth, channels, color;
    size_t stride;
    unsigned char *px;
    char chunks[1024];
};

static int chunk_cb(png_structp png, png_unknown_chunkp c)
{
    (void)png;
    (void)c;
    return 0; /* let libpng handle it */
}

/* Records every chunk name by peeking at the stream as it is read. */
struct src {
    FILE *f;
    char *chunks;
    size_t csize;
    unsigned long pos;
    unsigned char hdr[8];
    unsigned long next_chunk; /* offset of the next chunk header */
    unsigned long len_field;
};

static void read_cb(png_structp png, png_bytep out, size_t n)
{
    struct src *s = png_get_io_ptr(png);
    if (fread(out, 1, n, s->f) != n) png_error(png, "truncated");
    /* walk chunk headers: [len 4][type 4] ... [crc 4] */
    for (size_t i = 0; i < n; i++) {
        unsigned long at = s->pos + i;
        if (at >= 8 && at >= s->next_chunk && at < s->next_chunk + 8) {
            unsigned k = (unsigned)(at - s->next_chunk);
            s->hdr[k] = out[i];
            if (k == 7) {
                unsigned long len = ((unsigned long)s->hdr[0] << 24) | ((unsigned long)s->hdr[1] << 16) |
                                    ((unsigned long)s->hdr[2] << 8) | s->hdr[3];
                char name[6];
                memcpy(name, s->hdr + 4, 4);
                name[4] = ' ';
                name[5] = '\0';
                /* collapse runs of IDAT */
                size_t cl = strlen(s->chunks);
                if (!(cl >= 5 && !strcmp(name, "IDAT ") && !strcmp(s->chunks + cl - 5, "IDAT ")) &&
                    cl + 6 < s->csize)
                    strcat(s->chunks, name);
                s->next_chunk = s->next_chunk + 12 + len;
            }
        }
    }
    s->pos += n;
}

static int load(const char *path, struct img *im)
{
    memset(im, 0, sizeof *im);
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "pngdiff: cannot open %s\n", path);
        return -1;
    }
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!info) {
        fclose(f);
        return -1;
    }
    struct src s = {f, im->chunks, sizeof im->chunks, 0, {0}, 8, 0};
    unsigned char *volatile px = NULL;
    if (setjmp(png_jmpbuf(png))) {
        fprintf(stderr, "pngdiff: %s is not a valid PNG\n", path);
        png_destroy_read_struct(&png, &info, NULL);
        free(px);
        fclose(f);
        return -1;
    }
    png_set_read_fn(png, &s, read_cb);
    png_set_read_user_chunk_fn(png, NULL, chunk_cb);
    png_read_info(png, info);
    im->w = png_get_image_width(png, info);
    im->h = png_get_image_height(png, info);
    im->depth = png_get_bit_depth(png, info);
    im->channels = png_get_channels(png, info);
    im->color = png_get_color_type(png, info);
    im->stride = png_get_rowbytes(png, info);
    px = malloc(im->stride * im->h + 1);
    if (!px) png_error(png, "out of memory");
    for (png_uint_32 y = 0; y < im->h; y++) png_read_row(png, px + y * im->stride, NULL);
    png_read_end(png, info);
    /* trailing garbage after IEND is an error too */
    if (fgetc(f) != EOF) png_error(png, "bytes after IEND");
    im->px = px;
    png_destroy_read_struct(&png, &info, NULL);
    fclose(f);
    size_t cl = strlen(im->chunks);
    if (cl && im->chunks[cl - 1] == ' ') im->chunks[cl - 1] = '\0';
    return 0;
}

static unsigned sample(const struct img *im, png_uint_32 x, png_uint_32 y, int c)
{
    const unsigned char *p = im->px + y * im->stride;
    if (im->depth == 16) {
        size_t i = ((size_t)x * (size_t)im->channels + (size_t)c) * 2;
        return ((unsigned)p[i] << 8) | p[i + 1];
    }
    return p[(size_t)x * (size_t)im->channels + (size_t)c];
}

int main(int argc, char **argv)
{
    struct img a, b;
    if (argc == 5 && !strcmp(argv[1], "-p")) {
        if (load(argv[4], &a)) return 2;
        png_uint_32 x = (png_uint_32)strtoul(argv[2], NULL, 10), y = (png_uint_32)strtoul(argv[3], NULL, 10);
        if (x >= a.w || y >= a.h) {
            fprintf(stderr, "pngdiff: (%u, %u) is outside %ux%u\n", x, y, a.w, a.h);
            return 2;
        }
        for (int c = 0; c < a.channels; c++) printf(c ? " %u" : "%u", sample(&a, x, y, c));
        printf("\n");
        free(a.px);
        return 0;
    }
    if (argc == 3 && !strcmp(argv[1], "-r")) {
        if (load(argv[2], &a)) return 2;
        printf("%lu %lu %d %d\n", (unsigned long)a.w, (unsigned long)a.h, a.depth, a.channels);
        fwrite(a.px, 1, a.stride * a.h, stdout);
        free(a.px);
        return fflush(stdout) ? 2 : 0;
    }
    if (argc == 2) {
        if (load(argv[1], &a)) return 2;
        printf("%u %u %d %d %s\n", a.w, a.h, a.depth, a.channels, a.chunks);
        free(a.px);
        return 0;
    }
    if (argc != 3) {
        fprintf(stderr, "usage: pngdiff A.png [B.png] | pngdiff -p X Y A.png\n");
        return 2;
    }
    if (load(argv[1], &a)) return 2;
    if (load(argv[2], &b)) {
        free(a.px);
        return 2;
    }
    int rc = 0;
    if (a.w != b.w || a.h != b.h || a.depth != b.depth || a.channels != b.channels) {
        printf("header differs: %ux%u depth %d channels %d vs %ux%u depth %d channels %d\n", a.w, a.h,
               a.depth, a.channels, b.w, b.h, b.depth, b.channels);
        rc = 1;
    } else {
        for (png_uint_32 y = 0; y < a.h && !rc; y++)
            for (png_uint_32 x = 0; x < a.w && !rc; x++)
                for (int c = 0; c < a.channels && !rc; c++)
                    if (sample(&a, x, y, c) != sample(&b, x, y, c)) {
                        printf("pixel (%u, %u) channel %d: %u vs %u\n", x, y, c, sample(&a, x, y, c),
                               sample(&b, x, y, c));
                        rc = 1;
                    }
    }
    if (!rc) printf("same\n");
    free(a.px);
    free(b.px);
    return rc;
}
