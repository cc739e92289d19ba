/* scene.c -- request body -> validated struct scene (see scene.h).
 *
 * Three passes:
 *   1. json_check() on the raw bytes: everything that makes the body not
 *      JSON (400), which cJSON would let through or get wrong.
 *   2. cJSON builds the tree; one pre-order walk numbers every value (the
 *      number is kept in cJSON's valueint, which cJSON fills for numbers only
 *      and this file never reads) and applies json_check's notes.
 *   3. The validator walks the tree once, filling the scene and every
 *      default. Every check is tied to a position in document order: 2 * the
 *      ordinal of the value it points at, or 2 * (last ordinal inside an
 *      object) + 1 for a member the object lacks (a missing `type`, `sphere`
 *      or `points`, a default that conflicts). Only the error with the
 *      smallest position is kept, so the reported error is the first in
 *      document order however the checks are sequenced, cross-member checks
 *      (look_at == eye, up parallel to the view, region inside the image,
 *      points at the centre, the pixel limit) included.
 *
 * On /v1/intensities the root's "points" takes a short cut when it is plain
 * (an array of [number, number, number]): json_check reads its numbers
 * straight into the points array (json_number: strtod's double, bit for bit)
 * and cJSON sees "[]" in its place, the ordinals of everything after it kept;
 * read_points_fast then checks the count and each number's range: no cJSON
 * node, strtod call or JSON pointer per number, which is most of what a
 * large request costs otherwise. Whenever that parse fails for any reason
 * but memory, scene_parse parses again without the short cut, so every 400 and
 * 422 -- which one, its pointer, its detail -- is the general path's own.
 * tests/unit/test_fastparse.c and tests/fuzz/fuzz_fastparse.c hold the two
 * paths to the same outcome.
 */
#include "scene.h"

#include <cjson/cJSON.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util/alloc.h"
#include "scene/json_check.h"
#include "scene/scene_test.h"

#define TYPE(n) ((n)->type & 0xFF)
#define F_KEY_NUL (1 << 20) /* the member's key holds U+0000 (cJSON cut it short) */
#define F_VAL_NUL (1 << 21) /* the string holds U+0000 (cJSON cut it short) */
#define NONE SIZE_MAX

#define MAX_COORD 1e100
#define MIN_RADIUS 1e-100

static pthread_once_t hooks_once = PTHREAD_ONCE_INIT;

static void install_hooks(void)
{
    cJSON_Hooks h = {mem_alloc, mem_free};
    cJSON_InitHooks(&h);
}

/* ---- document order ---------------------------------------------------- */

static size_t ord(const cJSON *n) { return (size_t)(unsigned)n->valueint; }
static size_t at(const cJSON *n) { return 2 * ord(n); }

/* Just after everything inside n: where a member n lacks is placed. */
static size_t end_of(const cJSON *n)
{
    while (n->child) {
        const cJSON *c = n->child;
        while (c->next)
            c = c->next;
        n = c;
    }
    return 2 * ord(n) + 1;
}

/* Numbers the values in pre-order and applies json_check's notes. Returns the
 * count, which must equal json_check's. Recursion is bounded by JSON_MAX_DEPTH. */
static void number_values(cJSON *n, size_t *next, const struct json_check *jc, size_t *note)
{
    for (; n; n = n->next) {
        size_t o = (*next)++;
        n->valueint = (int)o;
        while (*note < jc->nnotes && jc->notes[*note].ordinal < o)
            (*note)++;
        if (*note < jc->nnotes && jc->notes[*note].ordinal == o) {
            const struct json_note *x = &jc->notes[*note];
            if (x->kinds & JSON_NOTE_KEY_NUL) n->type |= F_KEY_NUL;
            if (x->kinds & JSON_NOTE_VALUE_NUL) n->type |= F_VAL_NUL;
            if (x->kinds & JSON_NOTE_LONG_NUMBER) n->valuedouble = x->number;
        }
        /* The fast-read points: cJSON holds "[]", the ordinals go on as in the body. */
        if (jc->points && o == jc->points_ordinal) *next += 4 * jc->npoints;
        if (n->child) number_values(n->child, next, jc, note);
    }
}

/* ---- the validator's state --------------------------------------------- */

struct vctx {
    enum scene_endpoint ep;
    const struct limits *lim;
    size_t best; /* position of the kept error, NONE = none yet */
    char ptr[sizeof((struct problem *)0)->pointer];
    char detail[sizeof((struct problem *)0)->detail];
    char path[sizeof((struct problem *)0)->pointer]; /* pointer of the value being read */
    int oom;
    /* json_check's fast-read root "points" (JSON_CHECK_FAST_POINTS): */
    double (*fp)[3]; /* owned until read_points_fast takes it */
    size_t fp_n, fp_ord;
    int fp_used; /* json_check read them */
    int fp_bad;  /* they hold a problem: the general path must say which */
};

static void verr(struct vctx *v, size_t pos, const char *ptr, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void verr(struct vctx *v, size_t pos, const char *ptr, const char *fmt, ...)
{
    if (pos >= v->best) return;
    v->best = pos;
    snprintf(v->ptr, sizeof v->ptr, "%s", ptr ? ptr : v->path);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(v->detail, sizeof v->detail, fmt, ap);
    va_end(ap);
}

/* Appends a token to v->path; returns the old length to pop back to, or
 * NONE (path unchanged) when it does not fit. */
static size_t push(struct vctx *v, const char *token)
{
    size_t mark = strlen(v->path);
    return problem_pointer_push(v->path, sizeof v->path, token) == 0 ? mark : NONE;
}

static size_t push_index(struct vctx *v, size_t i)
{
    char t[24], *q = t + sizeof t - 1;
    *q = '\0';
    do {
        *--q = (char)('0' + i % 10);
        i /= 10;
    } while (i);
    return push(v, q);
}

static void pop(struct vctx *v, size_t mark)
{
    if (mark != NONE) v->path[mark] = '\0';
}

/* A pointer below the root, e.g. ptr_of(buf, "camera", "up"). */
static const char *ptr2(char *buf, size_t size, const char *a, const char *b)
{
    buf[0] = '\0';
    problem_pointer_push(buf, size, a);
    if (b) problem_pointer_push(buf, size, b);
    return buf;
}

/* ---- describing what was found ----------------------------------------- */

/* Shortest "%.*g" that reads back as the same double. */
static void fmt_num(double x, char *buf, size_t size)
{
    if (isinf(x)) {
        snprintf(buf, size, "%s",
                 x > 0 ? "a number too large for a double (infinity)"
                       : "a number too large for a double (-infinity)");
        return;
    }
    if (floor(x) == x && fabs(x) < 1e17) {
        snprintf(buf, size, "%.0f", x);
        return;
    }
    for (int p = 1; p <= 17; p++) {
        snprintf(buf, size, "%.*g", p, x);
        if (strtod(buf, NULL) == x) return;
    }
}

/* Copies at most max bytes of s, whole UTF-8 characters only. */
static void clip(char *dst, size_t size, const char *s, size_t max)
{
    size_t n = strlen(s);
    int cut = 0;
    if (n > max) {
        n = max;
        while (n > 0 && (((unsigned char)s[n]) & 0xC0) == 0x80)
            n--;
        cut = 1;
    }
    if (n + 4 > size) n = size > 4 ? size - 4 : 0;
    memcpy(dst, s, n);
    strcpy(dst + n, cut ? "..." : "");
}

static void found(const cJSON *n, char *buf, size_t size)
{
    char t[96];
    switch (TYPE(n)) {
    case cJSON_Number:
        fmt_num(n->valuedouble, buf, size);
        break;
    case cJSON_String:
        if (n->type & F_VAL_NUL) {
            snprintf(buf, size, "a string containing U+0000");
        } else {
            clip(t, sizeof t, n->valuestring, 60);
            snprintf(buf, size, "the string \"%s\"", t);
        }
        break;
    case cJSON_True:
        snprintf(buf, size, "true");
        break;
    case cJSON_False:
        snprintf(buf, size, "false");
        break;
    case cJSON_NULL:
        snprintf(buf, size, "null");
        break;
    case cJSON_Object:
        snprintf(buf, size, "an object");
        break;
    case cJSON_Array: {
        size_t k = 0;
        for (const cJSON *c = n->child; c; c = c->next)
            k++;
        snprintf(buf, size, "an array of %zu element%s", k, k == 1 ? "" : "s");
        break;
    }
    default:
        snprintf(buf, size, "an unknown value");
        break;
    }
}

static void expected(struct vctx *v, const cJSON *n, const char *what)
{
    if (at(n) >= v->best) return; /* an earlier error is kept anyway */
    char f[160];
    found(n, f, sizeof f);
    verr(v, at(n), NULL, "expected %s, found %s", what, f);
}

static size_t count_children(const cJSON *n)
{
    size_t k = 0;
    for (const cJSON *c = n->child; c; c = c->next)
        k++;
    return k;
}

/* ---- unknown keys -------------------------------------------------------- */

/* Optimal-string-alignment distance (Damerau-Levenshtein with adjacent
 * transpositions), on at most the first 64 bytes of a. */
static size_t edit_distance(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    if (la > 64) la = 64;
    size_t d[65][33];
    if (lb > 32) lb = 32;
    for (size_t i = 0; i <= la; i++)
        d[i][0] = i;
    for (size_t j = 0; j <= lb; j++)
        d[0][j] = j;
    for (size_t i = 1; i <= la; i++) {
        for (size_t j = 1; j <= lb; j++) {
            size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
            size_t x = d[i - 1][j] + 1, y = d[i][j - 1] + 1, z = d[i - 1][j - 1] + cost;
            size_t m = x < y ? x : y;
            m = m < z ? m : z;
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] &&
                d[i - 2][j - 2] + 1 < m)
                m = d[i - 2][j - 2] + 1;
            d[i][j] = m;
        }
    }
    return d[la][lb];
}

static const char *closest(const char *key, const char *const *valid, size_t n)
{
    const char *best = valid[0];
    size_t bd = SIZE_MAX;
    for (size_t i = 0; i < n; i++) {
        size_t dd = edit_distance(key, valid[i]);
        if (dd < bd) {
            bd = dd;
            best = valid[i];
        }
    }
    return best;
}

static void list_keys(char *buf, size_t size, const char *const *valid, size_t n)
{
    buf[0] = '\0';
    for (size_t i = 0; i < n; i++) {
        size_t l = strlen(buf);
        snprintf(buf + l, size - l, "%s`%s`", i == 0 ? "" : i + 1 == n ? " and " : ", ", valid[i]);
    }
}

/* Member m of the object at v->path is not one of valid[]. */
static void unknown_key(struct vctx *v, const cJSON *m, const char *where, const char *const *valid,
                        size_t n)
{
    if (at(m) >= v->best) return;
    char keys[512], shown[96];
    list_keys(keys, sizeof keys, valid, n);
    if (m->type & F_KEY_NUL) {
        verr(v, at(m), NULL,
             "unknown key in %s: a key containing U+0000 is not a member of the contract "
             "(expected one of %s)",
             where, keys);
        return;
    }
    size_t mark = push(v, m->string);
    clip(shown, sizeof shown, m->string, 60);
    verr(v, at(m), NULL, "unknown key `%s` in %s: did you mean `%s`? (expected one of %s)%s", shown,
         where, closest(m->string, valid, n), keys,
         mark == NONE ? " (the key is too long for the pointer, which names its object)" : "");
    pop(v, mark);
}

static int key_index(const char *key, const char *const *keys, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (strcmp(key, keys[i]) == 0) return (int)i;
    return -1;
}

/* ---- typed values -------------------------------------------------------- */

enum vkind {
    V_ANY,   /* any finite number */
    V_COORD, /* |x| <= 1e100 */
    V_NONNEG /* x >= 0: colours, attenuation, shininess, exponent */
};

/* A finite number in *out; otherwise a 422 at n (v->path). */
static int want_number(struct vctx *v, const cJSON *n, enum vkind k, double *out)
{
    if (TYPE(n) != cJSON_Number) {
        expected(v, n, "a number");
        return -1;
    }
    double x = n->valuedouble;
    const char *want = NULL;
    if (!isfinite(x))
        want = "a finite number";
    else if (k == V_COORD && fabs(x) > MAX_COORD)
        want = "a coordinate of magnitude at most 1e100";
    else if (k == V_NONNEG && !(x >= 0))
        want = "a number >= 0";
    if (want) {
        char f[80];
        fmt_num(x, f, sizeof f);
        verr(v, at(n), NULL, "expected %s, found %s", want, f);
        return -1;
    }
    *out = x;
    return 0;
}

/* An array of exactly 3 numbers of kind k; errors at the array (length,
 * type) or at /K (the element). */
static int want_vec3(struct vctx *v, const cJSON *n, enum vkind k, const char *what, double out[3])
{
    if (TYPE(n) != cJSON_Array || count_children(n) != 3) {
        char e[96];
        snprintf(e, sizeof e, "%s: an array of exactly 3 numbers", what);
        expected(v, n, e);
        return -1;
    }
    int rc = 0;
    size_t i = 0;
    double tmp[3];
    for (const cJSON *c = n->child; c; c = c->next, i++) {
        size_t mark = push_index(v, i);
        if (want_number(v, c, k, &tmp[i])) rc = -1;
        pop(v, mark);
        if (rc) return -1;
    }
    memcpy(out, tmp, sizeof tmp);
    return 0;
}

static int want_bool(struct vctx *v, const cJSON *n, bool *out)
{
    if (TYPE(n) != cJSON_True && TYPE(n) != cJSON_False) {
        expected(v, n, "a boolean (true or false)");
        return -1;
    }
    *out = TYPE(n) == cJSON_True;
    return 0;
}

/* "one of \"a\", \"b\" or \"c\"" into e: what an enum member expects. */
static void one_of(char *e, size_t size, const char *const *names, size_t count)
{
    snprintf(e, size, "one of ");
    for (size_t i = 0; i < count; i++) {
        size_t l = strlen(e);
        snprintf(e + l, size - l, "%s\"%s\"",
                 i == 0           ? ""
                 : i + 1 == count ? " or "
                                  : ", ",
                 names[i]);
    }
}

static int want_enum(struct vctx *v, const cJSON *n, const char *const *names, size_t count,
                     int *out)
{
    if (TYPE(n) == cJSON_String && !(n->type & F_VAL_NUL)) {
        int i = key_index(n->valuestring, names, count);
        if (i >= 0) {
            *out = i;
            return 0;
        }
    }
    char e[256];
    one_of(e, sizeof e, names, count);
    expected(v, n, e);
    return -1;
}

/* An integral number in [lo, hi]; what names it in the detail. */
static int want_int(struct vctx *v, const cJSON *n, double lo, double hi, const char *what,
                    double *out)
{
    if (TYPE(n) != cJSON_Number) {
        char e[160];
        snprintf(e, sizeof e, "%s", what);
        expected(v, n, e);
        return -1;
    }
    double x = n->valuedouble;
    if (!isfinite(x) || floor(x) != x || x < lo || x > hi) {
        char f[80];
        fmt_num(x, f, sizeof f);
        const char *why = !isfinite(x)       ? ""
                          : floor(x) != x    ? ", which is not an integer"
                          : x > 4294967295.0 ? " (too large)"
                                             : "";
        verr(v, at(n), NULL, "expected %s, found %s%s", what, f, why);
        return -1;
    }
    *out = x;
    return 0;
}

static int is_zero3(const double a[3]) { return a[0] == 0 && a[1] == 0 && a[2] == 0; }

/* Scales a non-zero vector so its largest component is +-1 (safe from
 * overflow and underflow), for the parallel test. */
static void unitize(const double a[3], double out[3])
{
    double m = fmax(fabs(a[0]), fmax(fabs(a[1]), fabs(a[2])));
    for (int i = 0; i < 3; i++)
        out[i] = a[i] / m;
}

/* ---- the members ----------------------------------------------------------- */

struct seen {
    const cJSON *sphere, *material, *lights, *camera, *model, *image, *points, *terms;
    const cJSON *eye, *look_at, *up, *width, *height, *region;
    const cJSON *bit_depth, *encoding, *format; /* image members checked against each other */
    int center_ok, radius_ok, eye_ok, look_ok, up_ok, width_ok, height_ok, region_ok;
    int encoding_ok, format_ok;
    double rg[4];
    size_t npoints_ok; /* points read without error, from the first */
};

static const char *const sphere_keys[] = {"center", "radius"};

static void read_sphere(struct vctx *v, const cJSON *n, struct scene *sc, struct seen *s)
{
    if (TYPE(n) != cJSON_Object) {
        expected(v, n, "an object such as {\"center\": [0, 0, 0], \"radius\": 1}");
        s->center_ok = s->radius_ok = 0;
        return;
    }
    for (const cJSON *m = n->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, sphere_keys, 2);
        size_t mark = k >= 0 ? push(v, m->string) : NONE;
        if (k == 0) {
            s->center_ok = want_vec3(v, m, V_COORD, "a centre", sc->core.center) == 0;
        } else if (k == 1) {
            double r;
            s->radius_ok = 0;
            if (want_number(v, m, V_ANY, &r) == 0) {
                if (!(r >= MIN_RADIUS && r <= MAX_COORD)) {
                    char f[80];
                    fmt_num(r, f, sizeof f);
                    verr(v, at(m), NULL,
                         "expected a radius > 0, at least 1e-100 and at most 1e100, found %s", f);
                } else {
                    sc->core.radius = r;
                    s->radius_ok = 1;
                }
            }
        } else {
            unknown_key(v, m, "`sphere`", sphere_keys, 2);
        }
        pop(v, mark);
    }
}

static const char *const material_keys[] = {"ambient", "diffuse", "specular", "shininess",
                                            "emission"};

static void read_material(struct vctx *v, const cJSON *n, struct phong_material *mt)
{
    if (TYPE(n) != cJSON_Object) {
        expected(v, n, "an object (the material)");
        return;
    }
    for (const cJSON *m = n->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, material_keys, 5);
        size_t mark = k >= 0 ? push(v, m->string) : NONE;
        switch (k) {
        case 0:
            want_vec3(v, m, V_NONNEG, "a colour", mt->ambient);
            break;
        case 1:
            want_vec3(v, m, V_NONNEG, "a colour", mt->diffuse);
            break;
        case 2:
            want_vec3(v, m, V_NONNEG, "a colour", mt->specular);
            break;
        case 3:
            want_number(v, m, V_NONNEG, &mt->shininess);
            break;
        case 4:
            want_vec3(v, m, V_NONNEG, "a colour", mt->emission);
            break;
        default:
            unknown_key(v, m, "`material`", material_keys, 5);
        }
        pop(v, mark);
    }
}

/* The light types, indexed by enum phong_light_type: the contract's names
 * (the `type` member) and how a detail names a light of each. A new type is
 * a line in each, its defaults in light_defaults and its keys' bits below. */
static const char *const light_types[] = {
    [PHONG_LIGHT_AMBIENT] = "ambient",
    [PHONG_LIGHT_DIRECTIONAL] = "directional",
    [PHONG_LIGHT_POINT] = "point",
    [PHONG_LIGHT_SPOT] = "spot",
};
#define NLIGHT_TYPES (sizeof light_types / sizeof light_types[0])
static const char *const light_type_names[NLIGHT_TYPES] = {
    [PHONG_LIGHT_AMBIENT] = "an ambient light",
    [PHONG_LIGHT_DIRECTIONAL] = "a directional light",
    [PHONG_LIGHT_POINT] = "a point light",
    [PHONG_LIGHT_SPOT] = "a spot light",
};

/* Light keys, in the order details list them: every type takes `type`; the
 * rest the types whose bits light_key_types sets. */
enum light_key {
    LK_TYPE,
    LK_COLOR,
    LK_POSITION,
    LK_DIRECTION,
    LK_ATTENUATION,
    LK_CUTOFF,
    LK_EXPONENT,
    LK_AMBIENT,
    LK_DIFFUSE,
    LK_SPECULAR,
    NLIGHT_KEYS
};
static const char *const light_keys[NLIGHT_KEYS] = {
    [LK_TYPE] = "type",
    [LK_COLOR] = "color",
    [LK_POSITION] = "position",
    [LK_DIRECTION] = "direction",
    [LK_ATTENUATION] = "attenuation",
    [LK_CUTOFF] = "cutoff",
    [LK_EXPONENT] = "exponent",
    [LK_AMBIENT] = "ambient",
    [LK_DIFFUSE] = "diffuse",
    [LK_SPECULAR] = "specular",
};
#define B(t) (1u << (t))
#define ALL_TYPES ((1u << NLIGHT_TYPES) - 1)
#define LIT_TYPES (B(PHONG_LIGHT_DIRECTIONAL) | B(PHONG_LIGHT_POINT) | B(PHONG_LIGHT_SPOT))
static const unsigned light_key_types[NLIGHT_KEYS] = {
    [LK_TYPE] = ALL_TYPES,
    [LK_COLOR] = B(PHONG_LIGHT_AMBIENT),
    [LK_POSITION] = B(PHONG_LIGHT_POINT) | B(PHONG_LIGHT_SPOT),
    [LK_DIRECTION] = B(PHONG_LIGHT_DIRECTIONAL) | B(PHONG_LIGHT_SPOT),
    [LK_ATTENUATION] = B(PHONG_LIGHT_POINT) | B(PHONG_LIGHT_SPOT),
    [LK_CUTOFF] = B(PHONG_LIGHT_SPOT),
    [LK_EXPONENT] = B(PHONG_LIGHT_SPOT),
    [LK_AMBIENT] = LIT_TYPES,
    [LK_DIFFUSE] = LIT_TYPES,
    [LK_SPECULAR] = LIT_TYPES,
};

static void set3(double d[3], double a, double b, double c)
{
    d[0] = a;
    d[1] = b;
    d[2] = c;
}

/* The contract's defaults for a light of type t; members t does not use stay zero. */
static void light_defaults(struct phong_light *l, enum phong_light_type t)
{
    memset(l, 0, sizeof *l);
    l->type = t;
    if (t == PHONG_LIGHT_AMBIENT) {
        set3(l->color, 0.2, 0.2, 0.2);
        return;
    }
    set3(l->ambient, 0, 0, 0);
    set3(l->diffuse, 1, 1, 1);
    set3(l->specular, 1, 1, 1);
    if (t == PHONG_LIGHT_DIRECTIONAL) set3(l->direction, -1, -1, -1);
    if (t == PHONG_LIGHT_POINT) set3(l->position, 5, 5, 5);
    if (t == PHONG_LIGHT_SPOT) {
        set3(l->position, 0, 5, 5);
        set3(l->direction, 0, -1, -1);
        l->cutoff = 30;
        l->exponent = 0;
    }
    if (t == PHONG_LIGHT_POINT || t == PHONG_LIGHT_SPOT) set3(l->attenuation, 1, 0, 0);
}

/* The light's `type`, read before its other members (it decides which keys
 * are valid; its errors sit at its node): the type, or -1 after an error. */
static int read_light_type(struct vctx *v, const cJSON *n)
{
    const cJSON *tn = NULL;
    for (const cJSON *m = n->child; m; m = m->next)
        if (!(m->type & F_KEY_NUL) && strcmp(m->string, light_keys[LK_TYPE]) == 0) tn = m;
    int type = -1;
    size_t mark = push(v, light_keys[LK_TYPE]);
    if (tn) {
        want_enum(v, tn, light_types, NLIGHT_TYPES, &type);
    } else {
        char e[256];
        one_of(e, sizeof e, light_types, NLIGHT_TYPES);
        verr(v, end_of(n), NULL, "every light needs a `type`: expected %s, found no `type` member",
             e);
    }
    pop(v, mark);
    return type;
}

/* A spot light's cutoff: degrees in [0, 90] or exactly 180. */
static void read_cutoff(struct vctx *v, const cJSON *m, double *cutoff)
{
    if (TYPE(m) != cJSON_Number) {
        expected(v, m, "a cutoff angle in degrees, in [0, 90] or exactly 180");
        return;
    }
    double c = m->valuedouble;
    if ((c >= 0 && c <= 90) || c == 180) {
        *cutoff = c;
    } else {
        char f[80];
        fmt_num(c, f, sizeof f);
        verr(v, at(m), NULL,
             "expected a cutoff angle in degrees, in [0, 90] or exactly 180, found %s", f);
    }
}

/* Member m of a light (key k, valid for the light's type) into l. */
static void read_light_member(struct vctx *v, const cJSON *m, enum light_key k,
                              struct phong_light *l)
{
    switch (k) {
    case LK_COLOR:
        want_vec3(v, m, V_NONNEG, "a colour", l->color);
        break;
    case LK_POSITION:
        want_vec3(v, m, V_COORD, "a position", l->position);
        break;
    case LK_DIRECTION:
        if (want_vec3(v, m, V_COORD, "a direction", l->direction) == 0 && is_zero3(l->direction))
            verr(v, at(m), NULL, "expected a non-zero direction, found [0, 0, 0]");
        break;
    case LK_ATTENUATION:
        if (want_vec3(v, m, V_NONNEG, "attenuation terms [constant, linear, quadratic]",
                      l->attenuation) == 0 &&
            is_zero3(l->attenuation))
            verr(v, at(m), NULL,
                 "expected attenuation terms [constant, linear, quadratic] not all zero, "
                 "found [0, 0, 0]");
        break;
    case LK_CUTOFF:
        read_cutoff(v, m, &l->cutoff);
        break;
    case LK_EXPONENT:
        want_number(v, m, V_NONNEG, &l->exponent);
        break;
    case LK_AMBIENT:
        want_vec3(v, m, V_NONNEG, "a colour", l->ambient);
        break;
    case LK_DIFFUSE:
        want_vec3(v, m, V_NONNEG, "a colour", l->diffuse);
        break;
    case LK_SPECULAR:
        want_vec3(v, m, V_NONNEG, "a colour", l->specular);
        break;
    case LK_TYPE: /* read first, by read_light_type */
    case NLIGHT_KEYS:
        break;
    }
}

static void read_light(struct vctx *v, const cJSON *n, struct phong_light *out)
{
    if (TYPE(n) != cJSON_Object) {
        expected(v, n, "a light object with a \"type\"");
        return;
    }
    int type = read_light_type(v, n);
    /* without a type, the keys of every type are read (a spot's defaults) */
    struct phong_light l;
    light_defaults(&l, type >= 0 ? (enum phong_light_type)type : PHONG_LIGHT_SPOT);
    const char *valid[NLIGHT_KEYS];
    size_t nvalid = 0;
    for (size_t i = 0; i < NLIGHT_KEYS; i++)
        if (type < 0 || (light_key_types[i] & B(type))) valid[nvalid++] = light_keys[i];
    const char *where = type >= 0 ? light_type_names[type] : "a light";

    for (const cJSON *m = n->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, light_keys, NLIGHT_KEYS);
        if (k == LK_TYPE) continue;
        if (k < 0) {
            unknown_key(v, m, where, valid, nvalid);
            continue;
        }
        size_t mark = push(v, m->string);
        if (type >= 0 && !(light_key_types[k] & B(type))) {
            char keys[512];
            list_keys(keys, sizeof keys, valid, nvalid);
            verr(v, at(m), NULL, "`%s` is not a member of %s, which takes only %s", m->string,
                 where, keys);
        } else {
            read_light_member(v, m, (enum light_key)k, &l);
        }
        pop(v, mark);
    }
    if (type >= 0) *out = l;
}

static void read_lights(struct vctx *v, const cJSON *n, struct scene *sc)
{
    if (TYPE(n) != cJSON_Array) {
        expected(v, n, "an array of lights");
        return;
    }
    size_t count = count_children(n);
    if (count > v->lim->max_lights) {
        verr(v, at(n), NULL, "expected at most %zu lights (this server's limit), found %zu",
             v->lim->max_lights, count);
        return;
    }
    if (count == 0) return;
    sc->lights = mem_calloc(count, sizeof *sc->lights);
    if (!sc->lights) {
        v->oom = 1;
        return;
    }
    sc->core.nlights = count;
    size_t i = 0;
    for (const cJSON *c = n->child; c; c = c->next, i++) {
        size_t mark = push_index(v, i);
        read_light(v, c, &sc->lights[i]);
        pop(v, mark);
    }
}

static const char *const camera_keys[] = {"projection", "eye", "look_at",
                                          "up",         "fov", "view_height"};
static const char *const projections[] = {"perspective", "orthographic"};

static void read_camera(struct vctx *v, const cJSON *n, struct phong_camera *cam, struct seen *s)
{
    if (TYPE(n) != cJSON_Object) {
        expected(v, n, "an object (the camera)");
        s->eye_ok = s->look_ok = s->up_ok = 0;
        return;
    }
    for (const cJSON *m = n->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, camera_keys, 6);
        size_t mark = k >= 0 ? push(v, m->string) : NONE;
        double x;
        int e;
        switch (k) {
        case 0:
            if (want_enum(v, m, projections, 2, &e) == 0)
                cam->projection = (enum phong_projection)e;
            break;
        case 1:
            s->eye = m;
            s->eye_ok = want_vec3(v, m, V_COORD, "a position", cam->eye) == 0;
            break;
        case 2:
            s->look_at = m;
            s->look_ok = want_vec3(v, m, V_COORD, "a position", cam->look_at) == 0;
            break;
        case 3:
            s->up = m;
            s->up_ok = want_vec3(v, m, V_COORD, "an up vector", cam->up) == 0;
            if (s->up_ok && is_zero3(cam->up)) {
                verr(v, at(m), NULL, "expected a non-zero up vector, found [0, 0, 0]");
                s->up_ok = 0;
            }
            break;
        case 4:
            if (want_number(v, m, V_ANY, &x) == 0) {
                if (x > 0 && x < 180) {
                    cam->fov = x;
                } else {
                    char f[80];
                    fmt_num(x, f, sizeof f);
                    verr(v, at(m), NULL,
                         "expected a vertical field of view in degrees with 0 < fov < 180, "
                         "found %s",
                         f);
                }
            }
            break;
        case 5:
            if (want_number(v, m, V_ANY, &x) == 0) {
                if (x > 0 && x <= MAX_COORD) {
                    cam->view_height = x;
                } else {
                    char f[80];
                    fmt_num(x, f, sizeof f);
                    verr(v, at(m), NULL,
                         "expected a view height > 0 and at most 1e100 (world units), found %s", f);
                }
            }
            break;
        default:
            unknown_key(v, m, "`camera`", camera_keys, 6);
        }
        pop(v, mark);
    }
}

static const char *const model_keys[] = {"specular", "local_viewer"};
static const char *const spec_models[] = {"phong", "blinn-phong"};

static void read_model(struct vctx *v, const cJSON *n, struct scene *sc)
{
    if (TYPE(n) != cJSON_Object) {
        expected(v, n, "an object (the lighting model)");
        return;
    }
    for (const cJSON *m = n->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, model_keys, 2);
        size_t mark = k >= 0 ? push(v, m->string) : NONE;
        int e;
        if (k == 0) {
            if (want_enum(v, m, spec_models, 2, &e) == 0)
                sc->core.specular_model = (enum phong_specular_model)e;
        } else if (k == 1) {
            want_bool(v, m, &sc->core.local_viewer);
        } else {
            unknown_key(v, m, "`model`", model_keys, 2);
        }
        pop(v, mark);
    }
}

static const char *const image_keys[] = {"width",    "height", "background", "samples", "bit_depth",
                                         "encoding", "alpha",  "region",     "format",  "term"};
#define NIMAGE_KEYS 10
static const char *const encodings[] = {"linear", "srgb"};
static const char *const formats[] = {"png", "exr"};
/* in the order of enum scene_term */
static const char *const term_names[] = {"all", "emission", "ambient", "diffuse", "specular"};

static void read_region(struct vctx *v, const cJSON *m, struct seen *s)
{
    s->region = m;
    s->region_ok = 0;
    if (TYPE(m) != cJSON_Array || count_children(m) != 4) {
        expected(v, m, "a region: an array of 4 integers [x, y, w, h]");
        return;
    }
    size_t i = 0;
    for (const cJSON *c = m->child; c; c = c->next, i++) {
        size_t mk = push_index(v, i);
        double x;
        int bad = TYPE(c) != cJSON_Number || !isfinite(c->valuedouble) ||
                  floor(c->valuedouble) != c->valuedouble;
        static const char *const what[4] = {"an integer x >= 0", "an integer y >= 0",
                                            "an integer width w >= 1", "an integer height h >= 1"};
        if (!bad && c->valuedouble < (i < 2 ? 0 : 1)) bad = 2;
        if (bad) {
            char f[160];
            found(c, f, sizeof f);
            verr(v, at(c), NULL, "expected %s (region [x, y, w, h]), found %s%s", what[i], f,
                 bad == 1 && TYPE(c) == cJSON_Number && isfinite(c->valuedouble)
                     ? ", which is not an integer"
                     : "");
        } else {
            x = c->valuedouble;
            s->rg[i] = x;
        }
        pop(v, mk);
        if (bad) return;
    }
    s->region_ok = 1;
}

/* bit_depth and encoding against the format (1.1), once the whole image
 * object is read (format may come after them): "png" takes 8 or 16 and
 * either encoding, "exr" 16 (half) or 32 (float) and "linear" only. Each
 * error sits at the member that is wrong for the format, so document order
 * still decides which is reported. With a bad format only what no format
 * takes is an error (that format's own error comes first or is kept). */
static void check_image_format(struct vctx *v, struct phong_image *im, const struct scene *sc,
                               const struct seen *s)
{
    int fmt_known = !s->format || s->format_ok;
    int exr = fmt_known && sc->format == SCENE_FORMAT_EXR;
    im->bit_depth = exr ? 16 : 8; /* the format's default */
    if (s->bit_depth) {
        const cJSON *m = s->bit_depth;
        double d = TYPE(m) == cJSON_Number ? m->valuedouble : 0;
        int good = !fmt_known ? d == 8 || d == 16 || d == 32
                   : exr      ? d == 16 || d == 32
                              : d == 8 || d == 16;
        size_t mark = push(v, "bit_depth");
        if (good)
            im->bit_depth = (uint32_t)d;
        else if (!fmt_known)
            expected(v, m, "a bit depth of 8 or 16 (\"png\"), or 16 or 32 (\"exr\")");
        else if (exr)
            expected(v, m, "a bit depth of 16 (half) or 32 (float) for \"format\": \"exr\"");
        else if (d == 32)
            expected(v, m, "a bit depth of 8 or 16 (32-bit float is for \"format\": \"exr\")");
        else
            expected(v, m, "a bit depth of 8 or 16");
        pop(v, mark);
    }
    if (exr && s->encoding_ok && im->encoding == PHONG_ENCODING_SRGB) {
        size_t mark = push(v, "encoding");
        expected(v, s->encoding,
                 "\"linear\" for \"format\": \"exr\" (an OpenEXR file holds linear values, never "
                 "sRGB-encoded ones)");
        pop(v, mark);
    }
}

static void read_image(struct vctx *v, const cJSON *n, struct phong_image *im, struct scene *sc,
                       struct seen *s)
{
    if (TYPE(n) != cJSON_Object) {
        expected(v, n, "an object (the image)");
        s->width_ok = s->height_ok = 0;
        return;
    }
    for (const cJSON *m = n->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, image_keys, NIMAGE_KEYS);
        size_t mark = k >= 0 ? push(v, m->string) : NONE;
        double x;
        int e;
        bool b;
        switch (k) {
        case 0:
            s->width = m;
            s->width_ok = want_int(v, m, 1, 4294967295.0,
                                   "an integer width >= 1 (at most 4294967295)", &x) == 0;
            if (s->width_ok) im->width = (uint32_t)x;
            break;
        case 1:
            s->height = m;
            s->height_ok = want_int(v, m, 1, 4294967295.0,
                                    "an integer height >= 1 (at most 4294967295)", &x) == 0;
            if (s->height_ok) im->height = (uint32_t)x;
            break;
        case 2:
            want_vec3(v, m, V_NONNEG, "a colour", im->background);
            break;
        case 3:
            if (want_int(v, m, 1, 16, "an integer number of samples from 1 to 16", &x) == 0)
                im->samples = (uint32_t)x;
            break;
        case 4:
            s->bit_depth = m; /* checked against the format below */
            break;
        case 5:
            s->encoding = m;
            s->encoding_ok = want_enum(v, m, encodings, 2, &e) == 0;
            if (s->encoding_ok) im->encoding = (enum phong_encoding)e;
            break;
        case 6:
            if (want_bool(v, m, &b) == 0) im->alpha = b;
            break;
        case 7:
            read_region(v, m, s);
            break;
        case 8:
            s->format = m;
            s->format_ok = want_enum(v, m, formats, 2, &e) == 0;
            if (s->format_ok) sc->format = (enum scene_format)e;
            break;
        case 9:
            if (want_enum(v, m, term_names, 5, &e) == 0) sc->term = (enum scene_term)e;
            break;
        default:
            unknown_key(v, m, "`image`", image_keys, NIMAGE_KEYS);
        }
        pop(v, mark);
    }
    check_image_format(v, im, sc, s);
}

/* image.term (1.1) on a render: the term alone in place of I, attenuated,
 * clamped, averaged and encoded as I is. It is done here, by zeroing the
 * material coefficients of the other terms, and not in the core, because
 * that is exact on every path and needs no kernel of its own:
 * - in exact arithmetic, I with the other coefficients 0 is the term: each
 *   other term is a product with its coefficient k (ke itself; ka * color;
 *   att * spot * ka * La, kd * Ld * ndl, ks * Ls * s^n), every factor finite;
 * - in the core every path forms the weights k * L (finite by finite, so 0
 *   exactly), skips a light or term whose weights are all 0, and multiplies
 *   a weight by a factor that may have overflowed only through wmul (0 for
 *   a zero weight: no 0 * inf, no NaN); the float path caps its factors at
 *   1e30, so a zero weight adds +0 there. Adding +0 changes no bit (x + 0 = x
 *   for x >= 0), so the double paths compute exactly the term's own sum;
 * - a term scene is an ordinary valid scene, so phong_choose_path and the
 *   float path's certificate apply to it unchanged (the float path may even
 *   be chosen where I's shininess kept it out: with ks = 0 the power is not
 *   taken), and the bytes stay the DOUBLE path's.
 * The hits, alpha and the background do not depend on the material.
 * tests/unit/test_phong.c holds both paths to the MPFR reference's own
 * term images (ref_render_term computes the term directly). */
void scene_term_material(enum scene_term t, struct phong_material *m)
{
    if (t == SCENE_TERM_ALL) return;
    for (int c = 0; c < 3; c++) {
        if (t != SCENE_TERM_EMISSION) m->emission[c] = 0;
        if (t != SCENE_TERM_AMBIENT) m->ambient[c] = 0;
        if (t != SCENE_TERM_DIFFUSE) m->diffuse[c] = 0;
        if (t != SCENE_TERM_SPECULAR) m->specular[c] = 0;
    }
}

static void read_points(struct vctx *v, const cJSON *n, struct scene *sc, struct seen *s)
{
    if (TYPE(n) != cJSON_Array) {
        expected(v, n, "an array of points, each [x, y, z]");
        return;
    }
    size_t count = count_children(n);
    if (count < 1 || count > v->lim->max_points) {
        verr(v, at(n), NULL, "expected 1 to %zu points (this server's limit), found %zu",
             v->lim->max_points, count);
        return;
    }
    sc->points = mem_calloc(count, sizeof *sc->points);
    if (!sc->points) {
        v->oom = 1;
        return;
    }
    sc->npoints = count;
    size_t i = 0;
    for (const cJSON *c = n->child; c; c = c->next, i++) {
        size_t mark = push_index(v, i);
        int rc = want_vec3(v, c, V_COORD, "a point", sc->points[i]);
        pop(v, mark);
        if (rc) break; /* everything after it comes later in the document */
        s->npoints_ok = i + 1;
    }
}

/* The root's points as json_check read them: every one is an array of 3
 * numbers, so what is left to check is the count and each number's range.
 * Any problem is only flagged (the general path reports it, with the exact
 * pointer and detail: scene_parse runs it again). */
static void read_points_fast(struct vctx *v, const cJSON *n, struct scene *sc, struct seen *s)
{
    size_t count = v->fp_n;
    if (count < 1 || count > v->lim->max_points) {
        v->fp_bad = 1;
        verr(v, at(n), NULL, "expected 1 to %zu points (this server's limit), found %zu",
             v->lim->max_points, count);
        return;
    }
    sc->points = v->fp;
    sc->npoints = count;
    v->fp = NULL;
    const double *x = &sc->points[0][0];
    for (size_t i = 0; i < 3 * count; i++) {
        if (!isfinite(x[i]) || fabs(x[i]) > MAX_COORD) {
            v->fp_bad = 1;
            verr(v, at(n), NULL, "a point out of range");
            return;
        }
    }
    s->npoints_ok = count;
}

/* The scene's members; the last two belong to POST /v1/intensities only (a
 * render's details list the first NROOT_RENDER_KEYS). */
enum root_key {
    RK_SPHERE,
    RK_MATERIAL,
    RK_LIGHTS,
    RK_CAMERA,
    RK_MODEL,
    RK_IMAGE,
    RK_POINTS,
    RK_TERMS,
    NROOT_KEYS
};
#define NROOT_RENDER_KEYS RK_POINTS
static const char *const root_keys[NROOT_KEYS] = {
    [RK_SPHERE] = "sphere", [RK_MATERIAL] = "material", [RK_LIGHTS] = "lights",
    [RK_CAMERA] = "camera", [RK_MODEL] = "model",       [RK_IMAGE] = "image",
    [RK_POINTS] = "points", [RK_TERMS] = "terms",
};

/* ---- the whole scene ------------------------------------------------------- */

static void scene_defaults(struct scene *sc)
{
    memset(sc, 0, sizeof *sc);
    struct phong_scene *c = &sc->core;
    set3(c->center, 0, 0, 0);
    c->radius = 1;
    set3(c->material.ambient, 0.2, 0.2, 0.2);
    set3(c->material.diffuse, 0.8, 0.8, 0.8);
    set3(c->material.specular, 0, 0, 0);
    set3(c->material.emission, 0, 0, 0);
    c->material.shininess = 0;
    c->camera.projection = PHONG_PERSPECTIVE;
    set3(c->camera.up, 0, 1, 0);
    c->camera.fov = 45;
    c->camera.view_height = 2.5;
    c->specular_model = PHONG_MODEL_PHONG;
    c->local_viewer = true;
    c->image.width = 512;
    c->image.height = 512;
    set3(c->image.background, 0, 0, 0);
    c->image.samples = 1;
    c->image.bit_depth = 8;
    c->image.encoding = PHONG_ENCODING_LINEAR;
    c->image.alpha = false;
}

/* ---- validation, one object at a time: each member by its read_*, then
 * the checks across members (check_*), in an order that keeps the first
 * error (by position, verr) what it has always been ---- */

/* Member m of the root (key k) by its reader, noted in s. */
static void read_root_member(struct vctx *v, const cJSON *m, enum root_key k, struct scene *sc,
                             struct seen *s)
{
    struct phong_scene *core = &sc->core;
    switch (k) {
    case RK_SPHERE:
        s->sphere = m;
        read_sphere(v, m, sc, s);
        break;
    case RK_MATERIAL:
        s->material = m;
        read_material(v, m, &core->material);
        break;
    case RK_LIGHTS:
        s->lights = m;
        read_lights(v, m, sc);
        break;
    case RK_CAMERA:
        s->camera = m;
        read_camera(v, m, &core->camera, s);
        break;
    case RK_MODEL:
        s->model = m;
        read_model(v, m, sc);
        break;
    case RK_IMAGE:
        s->image = m;
        read_image(v, m, &core->image, sc, s);
        break;
    case RK_POINTS:
        s->points = m;
        if (v->ep == SCENE_FOR_INTENSITIES && v->fp_used && ord(m) == v->fp_ord)
            read_points_fast(v, m, sc, s);
        else if (v->ep == SCENE_FOR_INTENSITIES)
            read_points(v, m, sc, s);
        else
            verr(v, at(m), NULL,
                 "`points` belongs to POST /v1/intensities only: expected no `points` in a "
                 "scene for POST /v1/render");
        break;
    case RK_TERMS:
        s->terms = m;
        if (v->ep == SCENE_FOR_INTENSITIES)
            want_bool(v, m, &sc->terms);
        else
            verr(v, at(m), NULL,
                 "`terms` belongs to POST /v1/intensities only: expected no `terms` in a "
                 "scene for POST /v1/render");
        break;
    case NROOT_KEYS:
        break;
    }
}

/* The members every scene (or every intensities request) needs. */
static void check_required(struct vctx *v, size_t root_end, const struct seen *s)
{
    if (!s->sphere)
        verr(v, root_end, "/sphere",
             "the scene needs a `sphere`: expected a member such as \"sphere\": {\"center\": "
             "[0, 0, 0], \"radius\": 1}, found none");
    if (v->ep == SCENE_FOR_INTENSITIES && !s->points)
        verr(v, root_end, "/points",
             "POST /v1/intensities needs `points`: expected an array of 1 to %zu points [x, y, "
             "z], found no `points` member",
             v->lim->max_points);
}

/* The camera against the sphere: the eye and look_at defaults, a view
 * direction (into view, 0 when unknown) and an up vector not parallel to it. */
static void check_camera(struct vctx *v, size_t root_end, struct scene *sc, const struct seen *s,
                         double view[3])
{
    struct phong_scene *core = &sc->core;
    struct phong_camera *cam = &core->camera;
    char p[128];
    int sphere_ok = s->center_ok && s->radius_ok;
    if (!s->eye && sphere_ok) {
        set3(cam->eye, core->center[0], core->center[1], core->center[2] + 4 * core->radius);
    }
    if (!s->look_at && s->center_ok) memcpy(cam->look_at, core->center, sizeof cam->look_at);
    int eye_known = s->eye ? s->eye_ok : sphere_ok;
    int look_known = s->look_at ? s->look_ok : s->center_ok;
    size_t cam_end = s->camera ? end_of(s->camera) : root_end;
    set3(view, 0, 0, 0);
    int view_ok = 0;
    if (eye_known && look_known) {
        for (int i = 0; i < 3; i++)
            view[i] = cam->look_at[i] - cam->eye[i];
        if (is_zero3(view)) {
            char e[80], l[80];
            snprintf(e, sizeof e, "%s", s->eye ? "" : " (the default, sphere.center + (0, 0, 4r))");
            snprintf(l, sizeof l, "%s", s->look_at ? "" : " (the default, sphere.center)");
            verr(v, s->look_at ? at(s->look_at) : cam_end, ptr2(p, sizeof p, "camera", "look_at"),
                 "expected a look_at different from the eye, found look_at%s equal to eye%s: the "
                 "camera has no direction",
                 l, e);
        } else {
            view_ok = 1;
        }
    }
    if (view_ok && s->up_ok) {
        double a[3], b[3];
        unitize(view, a);
        unitize(cam->up, b);
        double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2],
               z = a[0] * b[1] - a[1] * b[0];
        if (x == 0 && y == 0 && z == 0)
            verr(v, s->up ? at(s->up) : cam_end, ptr2(p, sizeof p, "camera", "up"),
                 "expected an up vector not parallel to the view direction look_at - eye, found "
                 "up%s parallel to it",
                 s->up ? "" : " (the default, [0, 1, 0])");
    }
}

/* The image's pixel count against the limit, and its region inside it (the
 * whole image by default). */
static void check_image(struct vctx *v, size_t root_end, struct phong_image *im,
                        const struct seen *s)
{
    char p[128];
    if (s->width_ok && s->height_ok) {
        uint64_t px = (uint64_t)im->width * (uint64_t)im->height;
        if (px > v->lim->max_pixels)
            verr(v, s->image ? at(s->image) : root_end, ptr2(p, sizeof p, "image", NULL),
                 "expected at most %llu pixels (this server's limit), found width * height = %lu "
                 "* %lu = %llu",
                 (unsigned long long)v->lim->max_pixels, (unsigned long)im->width,
                 (unsigned long)im->height, (unsigned long long)px);
    }
    if (s->region && s->region_ok) {
        const double *r = s->rg;
        /* x, y >= 0 and w, h >= 1 hold (read_region); is it inside? Without a
         * valid width and height there is an error already, and the region's
         * numbers may not even fit a uint32_t: it is left alone. */
        int checked = s->width_ok && s->height_ok;
        int inside = checked && r[0] <= im->width && r[2] <= im->width - r[0] &&
                     r[1] <= im->height && r[3] <= im->height - r[1];
        if (!checked) {
            /* nothing to check against */
        } else if (!inside) {
            char f[4][40];
            for (int i = 0; i < 4; i++)
                fmt_num(r[i], f[i], sizeof f[i]);
            verr(v, at(s->region), ptr2(p, sizeof p, "image", "region"),
                 "expected a region [x, y, w, h] inside the %lu x %lu image, found [%s, %s, %s, "
                 "%s]",
                 (unsigned long)im->width, (unsigned long)im->height, f[0], f[1], f[2], f[3]);
        } else {
            for (int i = 0; i < 4; i++)
                im->region[i] = (uint32_t)r[i];
        }
    } else if (!s->region) {
        im->region[0] = im->region[1] = 0;
        im->region[2] = im->width;
        im->region[3] = im->height;
    }
}

/* No point at the sphere's centre (its projection onto the sphere is undefined). */
static void check_points(struct vctx *v, struct scene *sc, const struct seen *s)
{
    const double *C = sc->core.center;
    if (s->points && s->center_ok && sc->points && v->fp_used && ord(s->points) == v->fp_ord) {
        for (size_t i = 0; i < s->npoints_ok; i++) {
            if (sc->points[i][0] == C[0] && sc->points[i][1] == C[1] && sc->points[i][2] == C[2]) {
                v->fp_bad = 1;
                verr(v, at(s->points), "/points", "a point at the centre");
                break;
            }
        }
    } else if (s->points && s->center_ok && sc->points) {
        size_t i = 0;
        for (const cJSON *c = s->points->child; c && i < s->npoints_ok; c = c->next, i++) {
            if (sc->points[i][0] == C[0] && sc->points[i][1] == C[1] && sc->points[i][2] == C[2]) {
                char q[64];
                snprintf(q, sizeof q, "/points/%zu", i);
                verr(v, at(c), q,
                     "expected a point different from sphere.center (its projection onto the "
                     "sphere is undefined), found the centre itself");
                break;
            }
        }
    }
}

/* Without `lights`, the contract's two: ambient 0.2, and white from the eye
 * towards look_at (view). */
static void default_lights(struct vctx *v, struct scene *sc, const double view[3])
{
    sc->lights = mem_calloc(2, sizeof *sc->lights);
    if (!sc->lights) {
        v->oom = 1;
        return;
    }
    sc->core.nlights = 2;
    light_defaults(&sc->lights[0], PHONG_LIGHT_AMBIENT);
    light_defaults(&sc->lights[1], PHONG_LIGHT_DIRECTIONAL);
    memcpy(sc->lights[1].direction, view, sizeof sc->lights[1].direction);
}

/* The work limit (--max-work), once the scene is otherwise valid: the
 * numbers in the detail are then the scene's own, and what to lower is clear. */
static void check_work(struct vctx *v, const struct scene *sc, const struct seen *s, size_t root_end)
{
    if (v->best == NONE && !v->oom && !v->fp_bad) {
        uint64_t work = scene_work(sc, v->ep);
        if (work > v->lim->max_work) {
            size_t m = 0;
            for (size_t i = 0; i < sc->core.nlights; i++)
                m += sc->core.lights[i].type != PHONG_LIGHT_AMBIENT;
            if (v->ep == SCENE_FOR_INTENSITIES)
                verr(v, s->points ? at(s->points) : root_end, "/points",
                     "expected work at most %llu (this server's limit), found %zu points * (1 + "
                     "%zu non-ambient lights) = %llu: send fewer points or fewer lights",
                     (unsigned long long)v->lim->max_work, sc->npoints, m,
                     (unsigned long long)work);
            else
                verr(v, s->image ? at(s->image) : root_end, "/image",
                     "expected work at most %llu (this server's limit), found the region's %lu * "
                     "%lu pixels * samples %lu^2 * (1 + %zu non-ambient lights) = %llu: lower "
                     "image.width and image.height (or render a smaller image.region), "
                     "image.samples, or the number of lights",
                     (unsigned long long)v->lim->max_work, (unsigned long)sc->core.image.region[2],
                     (unsigned long)sc->core.image.region[3], (unsigned long)sc->core.image.samples, m,
                     (unsigned long long)work);
        }
    }
}

static void validate(struct vctx *v, const cJSON *root, struct scene *sc)
{
    struct seen s;
    memset(&s, 0, sizeof s);
    s.center_ok = s.radius_ok = s.eye_ok = s.look_ok = s.up_ok = 1;
    s.width_ok = s.height_ok = 1;
    size_t nroot = v->ep == SCENE_FOR_INTENSITIES ? NROOT_KEYS : NROOT_RENDER_KEYS;
    for (const cJSON *m = root->child; m; m = m->next) {
        int k = (m->type & F_KEY_NUL) ? -1 : key_index(m->string, root_keys, NROOT_KEYS);
        if (k < 0) {
            unknown_key(v, m, "the scene", root_keys, nroot);
            continue;
        }
        size_t mark = push(v, m->string);
        read_root_member(v, m, (enum root_key)k, sc, &s);
        pop(v, mark);
    }

    /* Members the document lacks, and the checks across members. */
    size_t root_end = end_of(root);
    double view[3];
    check_required(v, root_end, &s);
    check_camera(v, root_end, sc, &s, view);
    check_image(v, root_end, &sc->core.image, &s);
    check_points(v, sc, &s);
    if (!s.lights) {
        default_lights(v, sc, view);
        if (v->oom) return;
    }
    sc->core.lights = sc->lights;
    sc->material_given = sc->core.material;
    if (v->ep == SCENE_FOR_RENDER) scene_term_material(sc->term, &sc->core.material);

    check_work(v, sc, &s, root_end);
}

/* a * b, or UINT64_MAX if that overflows */
static uint64_t sat_mul(uint64_t a, uint64_t b)
{
    return b && a > UINT64_MAX / b ? UINT64_MAX : a * b;
}

uint64_t scene_work(const struct scene *sc, enum scene_endpoint endpoint)
{
    const struct phong_scene *c = &sc->core;
    uint64_t lights = 1;
    for (size_t i = 0; i < c->nlights; i++)
        lights += c->lights[i].type != PHONG_LIGHT_AMBIENT;
    if (endpoint == SCENE_FOR_INTENSITIES) return sat_mul(sc->npoints, lights);
    const struct phong_image *im = &c->image;
    uint64_t k = im->samples;
    return sat_mul(sat_mul((uint64_t)im->region[2] * im->region[3], k * k), lights);
}

void scene_free(struct scene *sc)
{
    if (!sc) return;
    mem_free(sc->lights);
    mem_free(sc->points);
    memset(sc, 0, sizeof *sc);
}

/* The points json_check read itself (JSON_CHECK_FAST_POINTS): the array,
 * its length and the ordinal of its first value. */
struct fast_points {
    double (*p)[3];
    size_t n, ord;
};

/* The body checked (json_check) and parsed into a cJSON tree, its values
 * numbered in document order; the points json_check read go to *fpts (NULL
 * if none; the caller frees them). NULL with err on failure (nothing to
 * free). *fast_used as parse_once's. */
static cJSON *parse_tree(const char *body, size_t len, unsigned flags, struct pool *pool,
                         struct fast_points *fpts, struct problem *err, int *fast_used)
{
    struct json_check jc;
    memset(fpts, 0, sizeof *fpts);
    if (json_check_opts(body, len, flags, pool, &jc, err)) {
        *fast_used = flags != 0; /* it may have read them before failing */
        return NULL;
    }
    /* The fast points leave jc here, to be freed on every path below. */
    double(*fp)[3] = jc.points;
    size_t fp_n = jc.npoints, fp_ord = jc.points_ordinal;
    *fast_used = fp != NULL;
    if (jc.nvalues > (size_t)INT32_MAX) {
        json_check_free(&jc);
        problem_set(err, 422, "", "expected at most %d JSON values, found %zu", INT32_MAX,
                    jc.nvalues);
        return NULL;
    }
    cJSON *root =
        cJSON_ParseWithLength(jc.patched ? jc.patched : body, jc.patched ? jc.patched_len : len);
    if (!root) {
        json_check_free(&jc);
        problem_set(err, 500, "", "out of memory while parsing the body");
        return NULL;
    }
    size_t next = 0, note = 0;
    number_values(root, &next, &jc, &note);
    size_t nvalues = jc.nvalues;
    jc.points = NULL; /* now fp's */
    json_check_free(&jc);
    if (next != nvalues) {
        mem_free(fp);
        cJSON_Delete(root);
        problem_set(err, 500, "", "internal error: the JSON reader and cJSON disagree");
        return NULL;
    }
    fpts->p = fp;
    fpts->n = fp_n;
    fpts->ord = fp_ord;
    return root;
}

/* One parse; with JSON_CHECK_FAST_POINTS, *fast_used says whether json_check
 * read the points (then any failure is to be decided by the general path). */
static int parse_once(const char *body, size_t len, enum scene_endpoint endpoint,
                      const struct limits *limits, unsigned flags, struct pool *pool,
                      struct scene *out, struct problem *err, int *fast_used)
{
    memset(out, 0, sizeof *out);
    *fast_used = 0;
    pthread_once(&hooks_once, install_hooks);
    struct limits dl = limits_default();
    if (!limits) limits = &dl;

    struct fast_points fpts;
    cJSON *root = parse_tree(body, len, flags, pool, &fpts, err, fast_used);
    if (!root) return -1;
    if (TYPE(root) != cJSON_Object) {
        char f[160];
        found(root, f, sizeof f);
        mem_free(fpts.p);
        cJSON_Delete(root);
        problem_set(err, 422, "", "expected a JSON object (a scene), found %s", f);
        return -1;
    }

    struct vctx *v = mem_calloc(1, sizeof *v);
    if (!v) {
        mem_free(fpts.p);
        cJSON_Delete(root);
        problem_set(err, 500, "", "out of memory while validating the scene");
        return -1;
    }
    v->ep = endpoint;
    v->lim = limits;
    v->best = NONE;
    v->fp = fpts.p;
    v->fp_n = fpts.n;
    v->fp_ord = fpts.ord;
    v->fp_used = fpts.p != NULL;
    scene_defaults(out);
    validate(v, root, out);
    cJSON_Delete(root);
    mem_free(v->fp); /* when read_points_fast did not take them */
    int rc = 0;
    if (v->fp_bad && v->best == NONE) v->best = 0; /* never success with a flagged point */
    if (v->oom) {
        problem_set(err, 500, "", "out of memory while validating the scene");
        rc = -1;
    } else if (v->best != NONE) {
        problem_set(err, 422, v->ptr, "%s", v->detail);
        rc = -1;
    }
    mem_free(v);
    if (rc) scene_free(out);
    return rc;
}

int scene_parse_general(const char *body, size_t len, enum scene_endpoint endpoint,
                        const struct limits *limits, struct scene *out, struct problem *err)
{
    int used;
    return parse_once(body, len, endpoint, limits, 0, NULL, out, err, &used);
}

/* The fast points reader on /v1/intensities; whenever it was used and the
 * document fails (a bad point, an error elsewhere), the general path parses
 * it again, so every 400 and 422 is the general path's own. */
int scene_parse(const char *body, size_t len, enum scene_endpoint endpoint,
                const struct limits *limits, struct scene *out, struct problem *err)
{
    return scene_parse_threads(body, len, endpoint, limits, 1, NULL, out, err);
}

int scene_parse_threads(const char *body, size_t len, enum scene_endpoint endpoint,
                        const struct limits *limits, unsigned threads, struct pool *pool,
                        struct scene *out, struct problem *err)
{
    int used = 0;
    unsigned flags = endpoint == SCENE_FOR_INTENSITIES
                         ? JSON_CHECK_FAST_POINTS | JSON_CHECK_POINT_THREADS(threads)
                         : 0;
    if (!flags) return parse_once(body, len, endpoint, limits, 0, NULL, out, err, &used);
    int had = err->status != 0; /* problem_set keeps a problem already there */
    int rc = parse_once(body, len, endpoint, limits, flags, pool, out, err, &used);
    /* Out of memory (500) is the server's failure either way: not retried. */
    if (rc == 0 || !used || had || err->status == 500) return rc;
    memset(err, 0, sizeof *err);
    return parse_once(body, len, endpoint, limits, 0, NULL, out, err, &used);
}
