/* exrsame -- the EXR judge of the daemon tests: reads OpenEXR files with
 * OpenEXRCore (exrread.h) and compares tiles with the full image.
 *
 *   exrsame FULL.exr               prints "W H x0 y0 CHANNELS TYPE" of the data window
 *   exrsame FULL.exr TILE.exr ...  prints "same" if every tile's pixels (its data
 *                                  window) equal the same pixels of FULL bit for bit
 *
 * Exit 0 when it printed "same" or the header, 1 otherwise (with the reason).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "exrread.h"

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 1 << 16, n = 0;
    char *p = malloc(cap);
    size_t k;
    while (p && (k = fread(p + n, 1, cap - n, f)) > 0) {
        n += k;
        if (n == cap) {
            char *q = realloc(p, cap *= 2);
            if (!q) {
                free(p);
                p = NULL;
            }
            p = q;
        }
    }
    fclose(f);
    *len = n;
    return p;
}

static int load(const char *path, struct exrread *d)
{
    size_t len = 0;
    char *file = slurp(path, &len);
    if (!file) return -1;
    int rc = exrread(file, len, d);
    free(file);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: exrsame FULL.exr [TILE.exr ...]\n");
        return 2;
    }
    struct exrread full;
    if (load(argv[1], &full) != 0) {
        printf("%s: not readable by OpenEXRCore\n", argv[1]);
        return 1;
    }
    int fw = full.x1 - full.x0 + 1, ch = full.nch;
    size_t bpe = full.types[0] == EXR_PIXEL_FLOAT ? 4 : 2;
    if (argc == 2) {
        printf("%d %d %d %d %.*s %s\n", fw, full.y1 - full.y0 + 1, full.x0, full.y0, full.nch, full.names,
               bpe == 4 ? "float" : "half");
        free(full.px);
        return 0;
    }
    for (int a = 2; a < argc; a++) {
        struct exrread t;
        if (load(argv[a], &t) != 0) {
            printf("%s: not readable by OpenEXRCore\n", argv[a]);
            free(full.px);
            return 1;
        }
        if (t.nch != ch || t.types[0] != full.types[0] || t.x0 < full.x0 || t.y0 < full.y0 || t.x1 > full.x1 ||
            t.y1 > full.y1) {
            printf("%s: channels or window do not fit the full image\n", argv[a]);
            free(t.px);
            free(full.px);
            return 1;
        }
        int tw = t.x1 - t.x0 + 1;
        for (int y = t.y0; y <= t.y1; y++) {
            const char *ft = (const char *)full.px + (((size_t)(y - full.y0) * fw) + (size_t)(t.x0 - full.x0)) * ch * bpe;
            const char *tt = (const char *)t.px + (size_t)(y - t.y0) * tw * ch * bpe;
            if (memcmp(ft, tt, (size_t)tw * ch * bpe)) {
                printf("%s: row %d differs from the full image\n", argv[a], y);
                free(t.px);
                free(full.px);
                return 1;
            }
        }
        free(t.px);
    }
    free(full.px);
    printf("same\n");
    return 0;
}
