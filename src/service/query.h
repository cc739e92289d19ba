/* query.h -- the query string of GET /v1/render?scene=... and /v1/intensities?scene=...
 *
 *   char *json; size_t len;
 *   struct problem pb = {0};
 *   if (query_scene(raw_query, max_body, &json, &len, &pb) != 0) return 400 (pb);
 *   ... scene_parse(json, len, ...) as for a POST body ...
 *   mem_free(json);
 *
 * The one parameter is `scene`: the JSON bytes of the scene, base64url
 * (RFC 4648 §5: '-' and '_' for '+' and '/'), the '=' padding optional.
 * Percent-escapes are undone first (so %3D for '=' works). The decoding is
 * Nettle's (base64url_decode_*, Debian's nettle-dev, which GnuTLS and so
 * libmicrohttpd already pull in); this file adds the strictness a URL needs:
 * no whitespace, padding only at the end and only as much as the length
 * calls for, and (Nettle's own rule) no stray bits in the last character.
 */
#ifndef PHONGD_QUERY_H
#define PHONGD_QUERY_H

#include <stddef.h>

#include "problem.h"

/* The kind of a 400 for a bad query (problem.h's 400 is about JSON bodies). */
#define QUERY_PROBLEM_TYPE "urn:phongd:problem:invalid-query"
#define QUERY_PROBLEM_TITLE "Query does not hold a base64url scene"

/* Decodes n bytes of base64url at in into out (room for n * 3 / 4 + 3 bytes),
 * its length in *outlen. Returns 0, or -1 with *bad_at set to the offset of
 * the first character that makes the input invalid (n when it is the length:
 * 4k + 1 characters, or padding missing its partner). Nothing is allocated. */
int query_base64url_decode(const char *in, size_t n, unsigned char *out, size_t *outlen,
                           size_t *bad_at);

/* Reads the scene of a GET's query string (the part after '?', without it;
 * NULL or "" when the URL has none). Returns 0 with the decoded bytes in
 * *json (mem_alloc'd, NUL-terminated, the caller frees) and their count in
 * *len; or -1 with a 400 problem in *pb (pointer "": the scene as a whole is
 * missing or unreadable) when `scene` is missing, given twice, empty or not
 * base64url, or when the query has another parameter (an unknown one is
 * refused, as an unknown JSON key is); a 414 problem when it decodes to more
 * than max_body bytes; a 500 problem when out of memory. */
int query_scene(const char *query, size_t max_body, char **json, size_t *len, struct problem *pb);

#endif
