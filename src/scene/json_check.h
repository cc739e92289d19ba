/* json_check.h -- the strict raw-JSON pass that runs before cJSON.
 *
 * cJSON is lenient where the contract is strict: it accepts "+1", "01", ".5",
 * control bytes as whitespace and in strings, invalid UTF-8, and it keeps
 * duplicate keys; it truncates at U+0000 and cannot read a number longer than
 * 63 characters. json_check() reads the raw bytes once, by RFC 8259 exactly:
 *
 *   - no byte-order mark, valid UTF-8 (no overlong forms, no surrogates,
 *     nothing above U+10FFFF), no unpaired surrogate in a \u escape;
 *   - the grammar exactly, one value, nothing but whitespace after it;
 *   - nesting at most JSON_MAX_DEPTH deep (well below cJSON's 1000, and
 *     without recursion on the input's say-so: 100 000 '[' is a clean 400);
 *   - no key twice in one object (compared after unescaping), at any depth.
 *
 * Each failure is a 400 problem (the pointer of the second key for a
 * duplicate, "" otherwise; the detail gives the byte offset). What cJSON
 * would get wrong in a valid document is returned as notes keyed by the
 * value's ordinal (its position in a pre-order walk, the root being 0), for
 * scene.c to apply to the cJSON tree.
 *
 *   struct json_check jc;
 *   if (json_check(body, len, &jc, &pb) != 0) return -1;   // pb: 400 (or 500)
 *   cJSON *root = cJSON_ParseWithLength(jc.patched ? jc.patched : body,
 *                                       jc.patched ? jc.patched_len : len);
 *   ...
 *   json_check_free(&jc);
 */
#ifndef PHONGD_JSON_CHECK_H
#define PHONGD_JSON_CHECK_H

#include <stddef.h>

#include "problem.h"

#define JSON_MAX_DEPTH 512

enum json_note_kind {
    JSON_NOTE_KEY_NUL = 1,    /* the member's key contains U+0000 */
    JSON_NOTE_VALUE_NUL = 2,  /* the string value contains U+0000 */
    JSON_NOTE_LONG_NUMBER = 4 /* a number cJSON cannot read: use .number */
};

struct json_note {
    size_t ordinal; /* pre-order index of the value (a member's value for a key note) */
    int kinds;      /* enum json_note_kind bits */
    double number;  /* JSON_NOTE_LONG_NUMBER: the value, by strtod of the whole text */
};

struct json_check {
    struct json_note *notes; /* sorted by ordinal, one per ordinal; nnotes of them */
    size_t nnotes;
    size_t nvalues;     /* values in the document */
    char *patched;      /* when non-NULL: the text for cJSON to parse instead of the
                           body: long numbers replaced by "0" and spaces, and the
                           fast-read "points" array (below) by "[]" */
    size_t patched_len; /* its length (len when only numbers were patched) */
    /* With JSON_CHECK_FAST_POINTS, when the root object's "points" is exactly
     * an array of [number, number, number] (no other value, numbers of at most
     * 63 characters): its numbers, each the double strtod gives, and where it
     * is. The array's ordinal is points_ordinal; the 4 * npoints values inside
     * it (the points and their numbers) follow it in the ordinals, though
     * cJSON sees an empty array. points is NULL otherwise (never for 0 points). */
    double (*points)[3];
    size_t npoints, points_ordinal;
};

struct pool; /* util/pool.h */

#define JSON_CHECK_FAST_POINTS 1u
/* With JSON_CHECK_FAST_POINTS: a large "points" array may be read by up to
 * n threads of json_check_opts' pool (n <= 255; 0 or 1, or no pool: by the
 * calling thread). Same outcome. */
#define JSON_CHECK_POINT_THREADS_SHIFT 8
#define JSON_CHECK_POINT_THREADS(n) (((unsigned)(n) & 0xffu) << JSON_CHECK_POINT_THREADS_SHIFT)

/* Checks len bytes (need not be NUL-terminated). Returns 0 and fills *out
 * (release with json_check_free), or -1 with a 400 problem in *err (500 when
 * out of memory); on error *out holds nothing to free. json_check_opts takes
 * JSON_CHECK_FAST_POINTS and the point threads' pool (util/pool.h, may be
 * NULL); the outcome (success or the problem) is the same
 * with and without it. */
int json_check(const char *body, size_t len, struct json_check *out, struct problem *err);
int json_check_opts(const char *body, size_t len, unsigned flags, struct pool *pool,
                    struct json_check *out, struct problem *err);

/* Reads one JSON number (RFC 8259 grammar exactly) at the start of the n
 * bytes at s: returns its length and the double strtod would give in *out
 * (bit for bit: Clinger's exact fast path for at most 2^53 and |exponent| <=
 * 22; up to 19 digits over 10^1..10^22 checked exactly in 128-bit integers;
 * strtod otherwise), or 0 when the bytes there do not start with a JSON
 * number or it is longer than 63 characters. What follows is not looked at. */
size_t json_number(const char *s, size_t n, double *out);

void json_check_free(struct json_check *jc);

#endif
