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

#include <stddef.h>

#include "phong.h"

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

/* The same, printed by up to nthreads threads (each a slice of every
 * array; 1, or fewer than 200 000 triples, prints on the calling thread),
 * into the one block returned. Identical bytes. */
char *intensities_to_json_mt(const double (*rgb)[3], size_t n, const struct phong_terms *terms,
                             unsigned nthreads, size_t *len);

#endif
