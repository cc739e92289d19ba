/* intensities_ref.inc -- the reference printer and writer for test_intensities.c's
 * differential test, written from the contract's rule with libc alone: nothing of
 * src/ is included or copied (no decimal tables, no integer arithmetic of the
 * printer under test), so a bug the two shared could not hide. Slow on purpose.
 *
 * The rule (src/output/intensities.c's header): a finite double is printed as the
 * first of its correctly rounded 15, 16 and 17 significant digits that strtod
 * reads back as the same double (17 always does), trailing zeros dropped; "0"
 * and "-0" for zeros, "null" for NaN and the infinities. With the leading digit
 * at 10^k, the digits are laid out positionally for -4 <= k <= 20 (and k = -5
 * when there are at most 4 of them), else as d.ddd e[+-]k, the exponent
 * without leading zeros. glibc's printf is exact (correctly rounded, ties to
 * even), so "%.*e" gives the correctly rounded digits.
 *
 * The JSON writer: {"rgb":[[r,g,b],...]} and, with terms,
 * ,"terms":{"emission":[...],"ambient":[...],"diffuse":[...],"specular":[...]}
 * before the closing brace; a NULL member is []. Returned buffers are malloc'd. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static size_t ref_format_double(double v, char *buf)
{
    if (isnan(v) || isinf(v)) {
        strcpy(buf, "null");
        return 4;
    }
    if (v == 0) {
        strcpy(buf, signbit(v) ? "-0" : "0");
        return strlen(buf);
    }
    char e[64];
    for (int prec = 15; prec <= 17; prec++) {
        snprintf(e, sizeof e, "%.*e", prec - 1, v);
        if (strtod(e, NULL) == v) break;
    }
    /* e is [-]d.ddd...e[+-]XX */
    const char *p = e;
    int neg = *p == '-';
    if (neg) p++;
    char dig[24];
    int n = 0;
    for (; *p && *p != 'e'; p++)
        if (*p >= '0' && *p <= '9') dig[n++] = *p;
    int k = atoi(p + 1);
    while (n > 1 && dig[n - 1] == '0') n--;
    char *o = buf;
    if (neg) *o++ = '-';
    if (k <= 20 && (k >= -4 || (k == -5 && n <= 4))) {
        if (k < 0) {
            *o++ = '0';
            *o++ = '.';
            for (int z = 0; z < -k - 1; z++) *o++ = '0';
            for (int i = 0; i < n; i++) *o++ = dig[i];
        } else {
            for (int i = 0; i <= k || i < n; i++) {
                if (i == k + 1) *o++ = '.';
                *o++ = i < n ? dig[i] : '0';
            }
        }
        *o = '\0';
    } else {
        *o++ = dig[0];
        if (n > 1) {
            *o++ = '.';
            for (int i = 1; i < n; i++) *o++ = dig[i];
        }
        sprintf(o, "e%c%d", k < 0 ? '-' : '+', k < 0 ? -k : k);
    }
    return strlen(buf);
}

struct ref_buf {
    char *p;
    size_t n, cap;
};

static void ref_put(struct ref_buf *b, const char *s, size_t n)
{
    if (!b->p) return;
    if (b->n + n + 1 > b->cap) {
        size_t cap = (b->n + n + 1) * 2;
        char *q = realloc(b->p, cap);
        if (!q) {
            free(b->p);
            b->p = NULL;
            return;
        }
        b->p = q;
        b->cap = cap;
    }
    memcpy(b->p + b->n, s, n);
    b->n += n;
    b->p[b->n] = '\0';
}

static void ref_triples(struct ref_buf *b, const double (*t)[3], size_t n,
                        size_t (*fmt)(double, char *))
{
    char num[64];
    ref_put(b, "[", 1);
    for (size_t i = 0; t && i < n; i++) {
        ref_put(b, i ? ",[" : "[", i ? 2 : 1);
        for (int c = 0; c < 3; c++) {
            size_t k = fmt(t[i][c], num);
            ref_put(b, num, k);
            ref_put(b, c < 2 ? "," : "]", 1);
        }
    }
    ref_put(b, "]", 1);
}

/* fmt prints one number: ref_format_double, or (for bodies too large for it
 * to print in reasonable time) any printer already checked against it. */
static char *ref_to_json_with(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                              size_t (*fmt)(double, char *), size_t *len)
{
    struct ref_buf b = {malloc(64), 0, 64};
    ref_put(&b, "{\"rgb\":", 7);
    ref_triples(&b, rgb, n, fmt);
    if (terms) {
        static const char *const names[4] = {"emission", "ambient", "diffuse", "specular"};
        double(*const sets[4])[3] = {terms->emission, terms->ambient, terms->diffuse,
                                     terms->specular};
        ref_put(&b, ",\"terms\":{", 10);
        for (int s = 0; s < 4; s++) {
            char key[32];
            int kn = snprintf(key, sizeof key, "%s\"%s\":", s ? "," : "", names[s]);
            ref_put(&b, key, (size_t)kn);
            ref_triples(&b, (const double(*)[3])sets[s], n, fmt);
        }
        ref_put(&b, "}", 1);
    }
    ref_put(&b, "}", 1);
    *len = b.p ? b.n : 0;
    return b.p;
}

static char *ref_to_json(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                         size_t *len)
{
    return ref_to_json_with(rgb, n, terms, ref_format_double, len);
}
