/* test_cache.c -- src/service/cache.c: hits return the stored bytes, keys are
 * compared whole, LRU order, the byte bound, large entries refused, allocation
 * failure, and many threads at once never getting another key's answer.
 *
 * The file is included with a hash that has only four values, so every key
 * shares its hash with a quarter of the others: an entry found by its hash
 * alone would give a wrong answer, and the checks below would see it. */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "util/alloc.h"

#define CACHE_HASH(key, klen) ((void)(key), (uint64_t)(klen) & 3u)
#include "../../src/service/cache.c"

static const char PNG[] = "image/png";

/* the answer of key k: its bytes name the key, so a wrong answer shows */
static size_t answer_of(unsigned k, char *buf, size_t size)
{
    size_t n = (size_t)snprintf(buf, size, "answer-%u:", k);
    size_t want = 50 + (k * 37u) % 400u; /* lengths differ too */
    while (n < want && n + 1 < size) {
        buf[n] = (char)('a' + (k + n) % 26);
        n++;
    }
    buf[n] = 0;
    return n;
}

static size_t key_of(unsigned k, char *buf, size_t size)
{
    return (size_t)snprintf(buf, size, "scene-key-%u", k);
}

static int has(struct cache *c, unsigned k)
{
    char key[64], want[512];
    size_t kl = key_of(k, key, sizeof key), wl = answer_of(k, want, sizeof want);
    struct cache_hit h;
    if (cache_get(c, key, kl, &h) != 0) return 0;
    int ok = h.len == wl && !memcmp(h.body, want, wl) && h.body[h.len] == 0 &&
             h.content_type == PNG;
    mem_free(h.body);
    return ok ? 1 : -1;
}

static int put(struct cache *c, unsigned k)
{
    char key[64], ans[512];
    size_t kl = key_of(k, key, sizeof key), al = answer_of(k, ans, sizeof ans);
    return cache_put(c, key, kl, PNG, ans, al);
}

/* ---- concurrency ---- */

#define THREADS 8
#define KEYS 300
#define ROUNDS 4000

struct worker {
    struct cache *c;
    unsigned seed;
    unsigned wrong, hits;
};

static void *work(void *arg)
{
    struct worker *w = arg;
    unsigned s = w->seed;
    for (int i = 0; i < ROUNDS; i++) {
        s = s * 1103515245u + 12345u;
        unsigned k = (s >> 8) % KEYS;
        int r = has(w->c, k);
        if (r < 0) w->wrong++;
        if (r > 0) w->hits++;
        if (r == 0) put(w->c, k);
    }
    return NULL;
}

int main(void)
{
    check(cache_create(0) == NULL, "a cache of 0 bytes is off: cache_create returns NULL");
    struct cache_hit h;
    check(cache_get(NULL, "k", 1, &h) == -1 && h.body == NULL, "cache_get on NULL misses");
    check(cache_put(NULL, "k", 1, PNG, "v", 1) == -1, "cache_put on NULL stores nothing");
    check(cache_max_entry(NULL) == 0, "a NULL cache keeps no entry");
    cache_destroy(NULL);

    struct cache *c = cache_create(1 << 20);
    check(c != NULL, "a cache of 1 MiB is created");
    check(cache_max_entry(c) == (1u << 20) / CACHE_MAX_ENTRY_FRACTION,
          "the largest entry is a fraction of the size");
    check(has(c, 1) == 0, "an empty cache misses");
    check(put(c, 1) == 0, "an answer is stored");
    check(has(c, 1) == 1, "and comes back byte for byte, with its content type");
    check(has(c, 2) == 0, "another key misses");

    /* whole-key comparison: prefixes, extensions, one byte changed */
    char key[64];
    size_t kl = key_of(1, key, sizeof key);
    check(cache_get(c, key, kl - 1, &h) == -1, "a key's prefix misses");
    char longer[65];
    memcpy(longer, key, kl);
    longer[kl] = 'x';
    check(cache_get(c, longer, kl + 1, &h) == -1, "a key's extension misses");
    key[3] ^= 1;
    check(cache_get(c, key, kl, &h) == -1, "a key with one bit changed misses");
    /* keys that differ only after a NUL (binary keys) */
    check(cache_put(c, "a\0b", 3, PNG, "AB", 2) == 0 && cache_put(c, "a\0c", 3, PNG, "AC", 2) == 0,
          "binary keys are stored");
    int ok = cache_get(c, "a\0c", 3, &h) == 0 && h.len == 2 && !memcmp(h.body, "AC", 2);
    mem_free(h.body);
    check(ok, "keys are compared past a NUL byte");
    /* a second put under the same key keeps the first answer */
    check(cache_put(c, "a\0b", 3, PNG, "ZZZ", 3) == 0, "a second put under a key succeeds");
    ok = cache_get(c, "a\0b", 3, &h) == 0 && h.len == 2 && !memcmp(h.body, "AB", 2);
    mem_free(h.body);
    check(ok, "and leaves the stored answer as it was");
    /* an empty answer */
    check(cache_put(c, "empty", 5, PNG, "", 0) == 0, "an empty answer is stored");
    ok = cache_get(c, "empty", 5, &h) == 0 && h.len == 0 && h.body && h.body[0] == 0;
    mem_free(h.body);
    check(ok, "and comes back empty (NUL-terminated)");

    struct cache_stats st;
    cache_stats(c, &st);
    check(st.entries == 4 && st.hits >= 4 && st.misses >= 5, "the stats count entries, hits and misses");
    cache_destroy(c);

    /* the bound and the LRU order: entries of ~1 KiB in a cache of 10 KiB */
    c = cache_create(10 * 1024);
    char big[1024];
    memset(big, 'x', sizeof big);
    size_t each = 8 + 800 + CACHE_ENTRY_OVERHEAD;
    unsigned fit = (unsigned)(10 * 1024 / each);
    for (unsigned k = 0; k < fit; k++) {
        snprintf(key, sizeof key, "k%07u", k);
        cache_put(c, key, 8, PNG, big, 800);
    }
    cache_stats(c, &st);
    checkf(st.entries == fit && st.bytes == fit * each, "%u entries of %zu bytes fill the cache", fit,
           each);
    /* touch k0000000, then add one: the least recently used (k0000001) goes */
    check(cache_get(c, "k0000000", 8, &h) == 0, "the oldest entry is found");
    mem_free(h.body);
    cache_put(c, "knew0000", 8, PNG, big, 800);
    cache_stats(c, &st);
    check(st.bytes <= 10 * 1024, "the cache never holds more than its size");
    check(cache_get(c, "k0000001", 8, &h) == -1, "the least recently used entry was evicted");
    ok = cache_get(c, "k0000000", 8, &h) == 0;
    mem_free(h.body);
    check(ok, "the entry used just before survives");
    ok = cache_get(c, "knew0000", 8, &h) == 0;
    mem_free(h.body);
    check(ok, "the new entry is there");
    /* too large: over a quarter of the size */
    char huge[4000];
    memset(huge, 'y', sizeof huge);
    check(cache_put(c, "huge", 4, PNG, huge, sizeof huge) == -1,
          "an answer larger than the largest entry is not stored");
    check(cache_get(c, "huge", 4, &h) == -1, "and is not found");
    cache_stats(c, &st);
    check(st.entries >= fit - 1, "refusing it evicted nothing");
    cache_destroy(c);

    /* a cache too small for even the overhead stores nothing, and says so */
    c = cache_create(100);
    check(cache_put(c, "k", 1, PNG, "v", 1) == -1, "a 100-byte cache refuses an entry it cannot hold");
    cache_stats(c, &st);
    check(st.bytes == 0, "and stays empty");
    cache_destroy(c);

    /* allocation failure: put and get fail cleanly, the cache stays usable */
    c = cache_create(1 << 20);
    put(c, 7);
    mem_fail_after(0);
    check(put(c, 8) == -1, "a put that cannot allocate stores nothing");
    mem_fail_after(0);
    check(has(c, 7) == 0, "a get that cannot copy is a miss");
    mem_fail_after(-1);
    check(has(c, 7) == 1 && has(c, 8) == 0, "afterwards the cache holds what it held");
    /* growth of the table under failure: many entries, every 7th allocation failing */
    unsigned stored = 0, wrong = 0;
    for (unsigned k = 100; k < 2100; k++) {
        if (k % 7 == 0) mem_fail_after(0);
        if (put(c, k) == 0) stored++;
        mem_fail_after(-1);
    }
    for (unsigned k = 100; k < 2100; k++)
        if (has(c, k) < 0) wrong++;
    checkf(stored > 1000 && wrong == 0, "%u entries stored past table growth with failures, none wrong",
           stored);
    cache_destroy(c);

    /* threads: a small cache (evictions all the time) and mixed gets and puts */
    c = cache_create(48 * 1024);
    pthread_t t[THREADS];
    struct worker w[THREADS];
    for (int i = 0; i < THREADS; i++) {
        w[i] = (struct worker){c, 7u + (unsigned)i * 7919u, 0, 0};
        pthread_create(&t[i], NULL, work, &w[i]);
    }
    unsigned bad = 0, hits = 0;
    for (int i = 0; i < THREADS; i++) {
        pthread_join(t[i], NULL);
        bad += w[i].wrong;
        hits += w[i].hits;
    }
    cache_stats(c, &st);
    checkf(bad == 0 && hits > 0, "%d threads, %d lookups: %u hits, no answer for another key",
           THREADS, THREADS * ROUNDS, hits);
    check(st.bytes <= 48 * 1024, "the bound holds under concurrency");
    check(st.hits + st.misses == (uint64_t)THREADS * ROUNDS, "every lookup was counted once");
    cache_destroy(c);
    return test_report("test_cache");
}
