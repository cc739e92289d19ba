/* corevalues.c -- the core's own doubles for a /v1/intensities scene, for
 * tests/integration/daemon_endpoints.sh: the scene parsed as the daemon
 * parses it, phong_shade_points, and every value written as an exact hex
 * float (%a), one a line, in the order of the JSON body: the rgb triples,
 * then (with "terms": true) emission, ambient, diffuse, specular. The
 * printer under test is not involved: the suite reads each number the
 * daemon printed with strtod and compares the bits with these.
 *
 *   corevalues SCENE.json      exit 0, or 1 (unreadable / refused scene)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "phong.h"
#include "scene.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: corevalues SCENE.json\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    size_t cap = 1 << 16, len = 0;
    char *buf = malloc(cap);
    size_t k;
    while (buf && (k = fread(buf + len, 1, cap - len, f)) > 0) {
        len += k;
        if (len == cap) {
            char *nb = realloc(buf, cap *= 2);
            if (!nb) free(buf);
            buf = nb;
        }
    }
    fclose(f);
    if (!buf) return 1;
    struct limits lim = limits_default();
    lim.max_points = (size_t)-1;
    struct scene sc;
    struct problem pb = {0};
    memset(&sc, 0, sizeof sc);
    if (scene_parse(buf, len, SCENE_FOR_INTENSITIES, &lim, &sc, &pb) != 0) {
        fprintf(stderr, "%s: %d at '%s': %s\n", argv[1], pb.status, pb.pointer, pb.detail);
        return 1;
    }
    size_t n = sc.npoints, sets = sc.terms ? 5 : 1;
    double(*v)[3] = calloc(n * sets + 1, sizeof *v);
    if (!v) return 1;
    struct phong_terms terms = {v + n, v + 2 * n, v + 3 * n, v + 4 * n};
    phong_shade_points(&sc.core, (const double(*)[3])sc.points, n, v, sc.terms ? &terms : NULL, NULL);
    for (size_t i = 0; i < n * sets; i++)
        for (int c = 0; c < 3; c++) printf("%a\n", v[i][c]);
    free(v);
    free(buf);
    scene_free(&sc);
    return 0;
}
