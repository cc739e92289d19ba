/* fuzz_intensities.c -- libFuzzer target: the intensities JSON printer.
 *
 * Input: one flags byte, then raw 8-byte doubles (any bit pattern: NaN,
 * infinities, subnormals, -0). Flags: bit 0 asks for "terms"; bit 1 makes
 * the allocation numbered by bits 2..7 fail (alloc.h's hook), which must
 * give NULL and leak nothing.
 *
 * Checked:
 *   - intensities_format_double: at most INTENSITIES_DOUBLE_MAX characters,
 *     JSON number grammar, strtod() reads back the very same bits (-0 too);
 *     NaN and infinities print "null"; and it is the shortest of 15, 16, 17
 *     significant digits that round-trips (as intensities.h promises);
 *   - intensities_to_json: parses (cJSON) to {"rgb": [...]} (and "terms" with
 *     its four members), n triples each, every number the same double as
 *     the input (null for a non-finite one), len equal to strlen.
 */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "output/intensities.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FCHECK(cond, what, v)                                                              \
    do {                                                                                   \
        if (!(cond)) {                                                                     \
            fprintf(stderr, "fuzz_intensities: %s (value %a)\n", what, v);                 \
            abort();                                                                       \
        }                                                                                  \
    } while (0)

/* -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)? */
static int json_number(const char *s)
{
    if (*s == '-') s++;
    if (*s == '0') s++;
    else if (*s >= '1' && *s <= '9') while (*s >= '0' && *s <= '9') s++;
    else return 0;
    if (*s == '.') {
        s++;
        if (!(*s >= '0' && *s <= '9')) return 0;
        while (*s >= '0' && *s <= '9') s++;
    }
    if (*s == 'e' || *s == 'E') {
        s++;
        if (*s == '+' || *s == '-') s++;
        if (!(*s >= '0' && *s <= '9')) return 0;
        while (*s >= '0' && *s <= '9') s++;
    }
    return *s == '\0';
}

/* Significant digits of a printed number: mantissa digits without leading
 * and trailing zeros. */
static int sig_digits(const char *s)
{
    char d[64];
    int n = 0;
    for (; *s && *s != 'e' && *s != 'E'; s++)
        if (*s >= '0' && *s <= '9' && n < 63) d[n++] = *s;
    int a = 0, b = n;
    while (a < b && d[a] == '0') a++;
    while (b > a && d[b - 1] == '0') b--;
    return b - a;
}

static int same_double(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

static void check_format(double v)
{
    char buf[INTENSITIES_DOUBLE_MAX + 8];
    memset(buf, 'x', sizeof buf);
    size_t n = intensities_format_double(v, buf);
    FCHECK(n <= INTENSITIES_DOUBLE_MAX, "longer than INTENSITIES_DOUBLE_MAX", v);
    FCHECK(buf[n] == '\0' && strlen(buf) == n, "length or NUL wrong", v);
    if (!isfinite(v)) {
        FCHECK(strcmp(buf, "null") == 0, "non-finite not printed as null", v);
        return;
    }
    FCHECK(json_number(buf), "not a JSON number", v);
    char *end;
    double back = strtod(buf, &end);
    FCHECK(*end == '\0' && same_double(back, v), "does not read back as the same double", v);
    int d = sig_digits(buf);
    FCHECK(d <= 17, "more than 17 significant digits", v);
    for (int p = 15; p < d; p++) { /* a shorter of 15/16 digits must not round-trip */
        char alt[64];
        snprintf(alt, sizeof alt, "%.*g", p, v);
        FCHECK(!same_double(strtod(alt, NULL), v), "not the shortest of 15, 16, 17 digits", v);
    }
}

static int check_triples(const cJSON *arr, const double (*want)[3], size_t n)
{
    if (!cJSON_IsArray(arr) || (size_t)cJSON_GetArraySize(arr) != n) return 0;
    size_t i = 0;
    const cJSON *tri;
    cJSON_ArrayForEach(tri, arr) {
        if (!cJSON_IsArray(tri) || cJSON_GetArraySize(tri) != 3) return 0;
        int c = 0;
        const cJSON *x;
        cJSON_ArrayForEach(x, tri) {
            double w = want[i][c++];
            if (!isfinite(w)) {
                if (!cJSON_IsNull(x)) return 0;
            } else if (!cJSON_IsNumber(x) || !same_double(x->valuedouble, w)) {
                return 0;
            }
        }
        i++;
    }
    return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    int want_terms = data[0] & 1;
    long fail = (data[0] & 2) ? (long)(data[0] >> 2) : -1;
    size_t nd = (size - 1) / sizeof(double);
    if (nd > 3000) nd = 3000;
    size_t n = nd / 3;
    double *v = malloc((nd ? nd : 1) * sizeof *v);
    if (!v) return 0;
    memcpy(v, data + 1, nd * sizeof *v);
    for (size_t i = 0; i < nd; i++) check_format(v[i]);

    /* rgb and the four terms are views of the same numbers, rotated, so that
     * each list differs from the others. */
    double(*rgb)[3] = (double(*)[3])v;
    double *t = malloc((n ? n : 1) * 4 * sizeof(double[3]));
    if (!t) {
        free(v);
        return 0;
    }
    for (size_t k = 0; k < 4 * n * 3; k++) t[k] = v[(k + 1) % (n * 3 ? n * 3 : 1)];
    double(*tt)[3] = (double(*)[3])t;
    struct phong_terms terms = {tt, tt + n, tt + 2 * n, tt + 3 * n};

    size_t len = 0;
    mem_fail_after(fail);
    char *json = intensities_to_json((const double(*)[3])rgb, n, want_terms ? &terms : NULL, &len);
    mem_fail_after(-1);
    if (json) {
        FCHECK(strlen(json) == len, "len is not strlen", 0.0);
        cJSON *j = cJSON_ParseWithLength(json, len);
        FCHECK(j != NULL, "output is not JSON", 0.0);
        int ok = check_triples(cJSON_GetObjectItemCaseSensitive(j, "rgb"),
                               (const double(*)[3])rgb, n);
        const cJSON *jt = cJSON_GetObjectItemCaseSensitive(j, "terms");
        if (want_terms) {
            static const char *const names[4] = {"emission", "ambient", "diffuse", "specular"};
            ok = ok && cJSON_IsObject(jt) && cJSON_GetArraySize(jt) == 4;
            for (int m = 0; m < 4 && ok; m++)
                ok = check_triples(cJSON_GetObjectItemCaseSensitive(jt, names[m]),
                                   (const double(*)[3])(tt + m * n), n);
        } else {
            ok = ok && jt == NULL && cJSON_GetArraySize(j) == 1;
        }
        cJSON_Delete(j);
        FCHECK(ok, "output does not read back as the input doubles", 0.0);
        mem_free(json);
    } else {
        FCHECK(fail >= 0, "NULL without an allocation failure", 0.0);
    }
    free(t);
    free(v);
    return 0;
}
