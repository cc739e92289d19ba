/* pngsame -- do two PNG files hold the same image, pixel for pixel?
 *
 *   pngsame A.png B.png     exit 0 and "same WxH, D bit, C channels, chunks ..."
 *                           exit 1 and the first difference (header, colour-
 *                           space chunks, or the first differing sample)
 *                           exit 2 if a file cannot be read as PNG
 *
 * The scale test's judge of "the stitched tiles equal the full render". It
 * reads the samples untransformed (16-bit stays 16-bit), compares IHDR (size,
 * depth, colour type) and which of sRGB, gAMA, cHRM, iCCP each file carries,
 * and counts the differing samples. Independent of src/ on purpose.
 */
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct img {
    png_uint_32 w, h;
    int depth, ctype, channels;
    size_t rowbytes;
    unsigned char *px;
    char chunks[64]; /* the colour-space chunks present, in a fixed order */
};

/* The colour-space chunks as the file's bytes have them (libpng's
 * png_get_valid also reports a gAMA that an sRGB chunk merely implies). */
static void scan_chunks(FILE *f, char *out, size_t size)
{
    unsigned char hd[8];
    out[0] = '\0';
    if (fseek(f, 8, SEEK_SET) != 0) return;
    while (fread(hd, 1, 8, f) == 8) {
        unsigned long n = (unsigned long)hd[0] << 24 | (unsigned long)hd[1] << 16 |
                          (unsigned long)hd[2] << 8 | hd[3];
        if (!memcmp(hd + 4, "IDAT", 4) || !memcmp(hd + 4, "IEND", 4)) break;
        if (!memcmp(hd + 4, "sRGB", 4) || !memcmp(hd + 4, "gAMA", 4) ||
            !memcmp(hd + 4, "cHRM", 4) || !memcmp(hd + 4, "iCCP", 4)) {
            size_t l = strlen(out);
            snprintf(out + l, size - l, " %.4s", (const char *)(hd + 4));
        }
        if (fseek(f, (long)n + 4, SEEK_CUR) != 0) break;
    }
    if (!out[0]) snprintf(out, size, " none");
    rewind(f);
}

static int load(const char *path, struct img *im)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return -1;
    }
    scan_chunks(f, im->chunks, sizeof im->chunks);
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    png_bytep *rows = NULL;
    if (!info || setjmp(png_jmpbuf(png))) {
        fprintf(stderr, "%s: not a readable PNG\n", path);
        png_destroy_read_struct(&png, info ? &info : NULL, NULL);
        free(rows);
        fclose(f);
        return -1;
    }
    png_init_io(png, f);
    png_set_user_limits(png, 0x7fffffffL, 0x7fffffffL);
    png_read_info(png, info);
    int interlace;
    png_get_IHDR(png, info, &im->w, &im->h, &im->depth, &im->ctype, &interlace, NULL, NULL);
    im->channels = png_get_channels(png, info);
    if (interlace != PNG_INTERLACE_NONE) (void)png_set_interlace_handling(png);
    png_read_update_info(png, info);
    im->rowbytes = png_get_rowbytes(png, info);
    im->px = malloc(im->rowbytes * im->h);
    rows = malloc(sizeof *rows * im->h);
    if (!im->px || !rows) png_error(png, "out of memory");
    for (png_uint_32 y = 0; y < im->h; y++) rows[y] = im->px + (size_t)y * im->rowbytes;
    png_read_image(png, rows);
    png_read_end(png, NULL);
    png_destroy_read_struct(&png, &info, NULL);
    free(rows);
    fclose(f);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: pngsame A.png B.png\n");
        return 2;
    }
    struct img a, b;
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    if (load(argv[1], &a) != 0 || load(argv[2], &b) != 0) return 2;
    int rc = 0;
    if (a.w != b.w || a.h != b.h || a.depth != b.depth || a.ctype != b.ctype) {
        printf("differ: %ux%u %d bit colour type %d vs %ux%u %d bit colour type %d\n", (unsigned)a.w,
               (unsigned)a.h, a.depth, a.ctype, (unsigned)b.w, (unsigned)b.h, b.depth, b.ctype);
        rc = 1;
    } else if (strcmp(a.chunks, b.chunks)) {
        printf("differ: colour-space chunks%s vs%s\n", a.chunks, b.chunks);
        rc = 1;
    } else {
        size_t bps = (size_t)a.depth / 8, ndiff = 0, first = 0;
        size_t n = a.rowbytes * a.h;
        for (size_t i = 0; i < n; i++)
            if (a.px[i] != b.px[i]) {
                if (!ndiff) first = i;
                ndiff++;
            }
        if (ndiff) {
            size_t px = first / (bps * (size_t)a.channels);
            printf("differ: %zu of %zu sample bytes; the first at pixel (%zu, %zu) channel %zu\n", ndiff,
                   n, px % a.w, px / a.w, (first / bps) % (size_t)a.channels);
            rc = 1;
        } else {
            printf("same %ux%u, %d bit, %d channels, chunks%s\n", (unsigned)a.w, (unsigned)a.h,
                   a.depth, a.channels, a.chunks);
        }
    }
    free(a.px);
    free(b.px);
    return rc;
}
