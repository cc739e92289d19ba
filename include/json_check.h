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
 *   cJSON *root = cJSON_ParseWithLength(jc.patched ? jc.patched : body, len);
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
    size_t nvalues; /* values in the document */
    char *patched;  /* when non-NULL: the body with long numbers replaced by
                       "0" and spaces, for cJSON to parse instead (same length) */
};

/* Checks len bytes (need not be NUL-terminated). Returns 0 and fills *out
 * (release with json_check_free), or -1 with a 400 problem in *err (500 when
 * out of memory); on error *out holds nothing to free. */
int json_check(const char *body, size_t len, struct json_check *out, struct problem *err);

void json_check_free(struct json_check *jc);

#endif
