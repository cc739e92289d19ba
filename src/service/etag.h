/* etag.h -- the strong ETag of an answer, and If-None-Match (RFC 9110 §8.8.3, §13.1.2).
 *
 *   char tag[ETAG_SIZE];
 *   struct body key;
 *   body_init(&key, cache_max_entry(cache));        // or pass NULL: no key wanted
 *   bool keyed = etag_scene(&sc, SCENE_FOR_RENDER, PHONGD_VERSION, tag, &key);
 *   if (etag_none_match(if_none_match_header, tag)) ... 304 ...
 *   if (keyed) cache_get(cache, key.data, key.len, ...);
 *   body_free(&key);
 *
 * An answer of /v1/render or /v1/intensities is a pure function of the
 * normalized scene (scene_canonical) and of the server's version, so its tag
 * is the XXH3-128 hash of the version and the scene's canonical form, written
 * as 32 lowercase hex digits in quotes: "0123...ef". Two requests that mean the
 * same scene share it; any change to a member, or a new version, changes it.
 */
#ifndef PHONGD_ETAG_H
#define PHONGD_ETAG_H

#include <stdbool.h>

#include "scene.h"
#include "util/body.h"

#define ETAG_SIZE 35 /* '"' 32 hex '"' NUL */

/* Writes sc's tag into tag. If key is not NULL, appends the canonical form to
 * it as well, as far as key's limit allows: returns true when the whole form
 * is in key (a usable cache key), false when it did not fit or memory ran out
 * (key is then emptied) or key is NULL. */
bool etag_scene(const struct scene *sc, enum scene_endpoint endpoint, const char *version,
                char tag[ETAG_SIZE], struct body *key);

/* Does an If-None-Match field value (NULL = absent) match tag? True for "*"
 * and for a list of entity tags one of which equals tag by the weak comparison
 * (W/ prefixes ignored; RFC 9110 says If-None-Match compares weakly). A value
 * that is not a valid list of entity tags matches nothing past the bad part. */
bool etag_none_match(const char *if_none_match, const char *tag);

#endif
