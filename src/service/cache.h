/* cache.h -- the response cache: encoded answers kept by their key, least
 * recently used first out.
 *
 * USAGE
 *
 *   struct cache *c = cache_create(64u << 20);   // NULL when 0 (off) or out of memory
 *   struct cache_hit h;
 *   if (cache_get(c, key, klen, &h) == 0) {      // a copy of the stored answer
 *       send(h.content_type, h.body, h.len);
 *       mem_free(h.body);
 *   } else {
 *       ... render into body, len ...
 *       cache_put(c, key, klen, "image/png", body, len);   // copies; body stays the caller's
 *   }
 *   cache_destroy(c);
 *
 * KEYS. A key is any bytes; an answer is found only by a key equal to its own,
 * byte for byte (the table hashes keys with XXH3 to find the bucket, then
 * compares the whole key), so a hash collision can cost a lookup but never
 * serve another key's answer. phongd's keys are scene_canonical() forms:
 * the normalized scene and its endpoint.
 *
 * SIZE. An entry costs its key, its body and a fixed overhead
 * (CACHE_ENTRY_OVERHEAD); the sum over the entries never exceeds max_bytes.
 * An entry larger than max_bytes / CACHE_MAX_ENTRY_FRACTION is not stored,
 * so that one large answer cannot flush everything else (cache_max_entry()
 * says the bound, so a caller can skip building a key that could not be kept).
 * Putting an entry evicts the least recently used ones until it fits; a get
 * that finds an entry makes it the most recently used.
 *
 * THREADS. Every function may be called from any number of threads at once
 * (one mutex; a get copies the body outside it, holding a reference, so a
 * large copy does not stall the other threads, and an entry evicted meanwhile
 * is freed by the last reader).
 *
 * MEMORY. All allocation goes through util/alloc.h. A get or put that runs
 * out of memory behaves as a miss or as "not stored"; the cache stays valid.
 */
#ifndef PHONGD_CACHE_H
#define PHONGD_CACHE_H

#include <stddef.h>
#include <stdint.h>

#define CACHE_MAX_ENTRY_FRACTION 4u
#define CACHE_ENTRY_OVERHEAD 128u /* bytes counted per entry besides key and body */

struct cache;

/* A cache of at most max_bytes. Returns NULL when max_bytes is 0 (the cache
 * is off: every function below takes NULL and then does nothing, cache_get
 * missing) or when out of memory. */
struct cache *cache_create(size_t max_bytes);

/* Frees every entry and c. NULL is a no-op. No other call may be running. */
void cache_destroy(struct cache *c);

/* What cache_get returns: body is the caller's (mem_free), len bytes plus a
 * NUL after them; content_type is the static string given to cache_put. */
struct cache_hit {
    char *body;
    size_t len;
    const char *content_type;
};

/* Looks up the entry whose key is the klen bytes at key. Returns 0 and fills
 * *hit with a copy of its answer, or -1 (no such entry, c NULL, or out of
 * memory; *hit is then zeroed). Counts a hit or a miss (cache_stats). */
int cache_get(struct cache *c, const void *key, size_t klen, struct cache_hit *hit);

/* Stores a copy of key and body under key, content_type by reference (it must
 * be static storage). An entry already under that key is kept as it is (the
 * answer for a key never changes). Returns 0 if the answer is in the cache
 * afterwards, -1 if not (c NULL, too large, out of memory). */
int cache_put(struct cache *c, const void *key, size_t klen, const char *content_type,
              const void *body, size_t len);

/* The largest key + body an entry may have (0 for NULL). */
size_t cache_max_entry(const struct cache *c);

struct cache_stats {
    uint64_t hits, misses; /* cache_get results since creation */
    uint64_t bytes;        /* counted bytes of the entries held now */
    uint64_t entries;
};

/* A consistent snapshot (all zero for NULL). */
void cache_stats(struct cache *c, struct cache_stats *out);

#endif
