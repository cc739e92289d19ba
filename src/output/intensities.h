/* intensities.h -- the /v1/intensities response body.
 *
 *   size_t len;
 *   char *json = intensities_to_json(rgb, n, want_terms ? &terms : NULL, &len);
 *   ... mem_free(json);
 *
 * Every number is printed so that strtod() reads back the very same double:
 * the shortest of 15, 16 or 17 significant digits that does, found with exact
 * 128-bit integer arithmetic for the usual magnitudes and with snprintf +
 * strtod for the rest (subnormals, huge values).
 */
#ifndef PHONGD_INTENSITIES_H
#define PHONGD_INTENSITIES_H

#include <stdatomic.h>
#include <stddef.h>

#include "phong.h"

struct pool; /* util/pool.h */

/* Longest output of intensities_format_double, NUL excluded. */
#define INTENSITIES_DOUBLE_MAX 25

/* Writes v as a JSON number into buf (at least INTENSITIES_DOUBLE_MAX + 1
 * bytes), NUL-terminated; returns its length. Round-trips exactly; -0 is
 * "-0". A NaN or infinity (which the core never gives) is written as "null". */
size_t intensities_format_double(double v, char *buf);

/* {"rgb":[[r,g,b],...]} and, when terms is not NULL,
 * ,"terms":{"emission":[...],"ambient":[...],"diffuse":[...],"specular":[...]}
 * (a NULL member of terms is printed as zeros... never: every member must be
 * set). Returns a mem_alloc'd NUL-terminated string (length in *len) or NULL
 * when out of memory. */
char *intensities_to_json(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                          size_t *len);

/* The same, printed by up to nthreads threads of pool (util/pool.h; the
 * caller's included; 1, a NULL pool, or fewer than 200 000 triples over all
 * arrays prints on the calling thread), into the one block returned.
 * Identical bytes. NULL also when *cancel (cancel may be NULL) was set
 * while printing: the caller tells which by its flag. */
char *intensities_to_json_mt(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                             unsigned nthreads, struct pool *pool, const atomic_int *cancel,
                             size_t *len);

/* The same body in pieces, for printing on many threads or streaming:
 * piece k of intensities_doc_pieces(d) is a set's key (on its first
 * piece), per_piece triples of that set (fewer on the last ones) and its
 * closing brackets (on its last piece); the pieces in order are
 * intensities_to_json's bytes, and any piece may be printed on any thread
 * at any time. The doc points into rgb and terms, which must outlive it. */
#define INTENSITIES_MAX_SETS 5
struct intensities_doc {
    const double (*sets[INTENSITIES_MAX_SETS])[3]; /* rgb, then the terms (a NULL term: []) */
    size_t nsets, n, per_set;
};
void intensities_doc_init(struct intensities_doc *d, const double (*rgb)[3], size_t n,
                          const struct phong_terms *terms, size_t per_piece);
size_t intensities_doc_pieces(const struct intensities_doc *d);
/* Bytes piece k may need (its text is shorter). */
size_t intensities_piece_room(const struct intensities_doc *d, size_t k);
/* Prints piece k at out (intensities_piece_room bytes); returns its length
 * (no NUL). */
size_t intensities_piece(const struct intensities_doc *d, size_t k, char *out);
/* Piece k's set (0 rgb, then emission, ambient, diffuse, specular) and its
 * triples [*a, *b) of that set (a == b: none). */
size_t intensities_piece_span(const struct intensities_doc *d, size_t k, size_t *a, size_t *b);
/* Piece k printed from vals, the piece's own triples (vals[0] is triple *a
 * of intensities_piece_span; NULL when it has none): for a caller that
 * makes a piece's numbers only when it prints them, so that the doc's sets
 * need not exist (any non-NULL pointer marks a set that is not empty).
 * The same bytes as intensities_piece with those numbers. */
size_t intensities_piece_from(const struct intensities_doc *d, size_t k, const double (*vals)[3],
                              char *out);

#endif
