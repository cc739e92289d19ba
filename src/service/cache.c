/* cache.c -- an LRU of encoded answers under a mutex (see cache.h).
 *
 * Data: a chained hash table (power-of-two buckets, doubled when the entries
 * outnumber them) for lookup, and a doubly linked list in recency order
 * (head = most recently used) for eviction. Invariant, under the lock: an
 * entry is in the table exactly when it is in the list, and c->bytes is the
 * sum of their sizes. An entry taken out while a reader copies its body is
 * marked dead and freed by whoever drops the last reference.
 */
#include "service/cache.h"

#include <pthread.h>
#include <stdbool.h>
#include <string.h>
#include <xxhash.h>

#include "util/alloc.h"

struct entry {
    struct entry *hnext;         /* bucket chain */
    struct entry *prev, *next;   /* recency list */
    uint64_t hash;
    size_t klen, len, size;      /* size: what the entry counts against max_bytes */
    const char *content_type;
    unsigned refs;               /* readers copying the body now */
    bool dead;                   /* out of the table and list; free at refs == 0 */
    unsigned char *key;          /* klen bytes, then body: len bytes + NUL */
    unsigned char *body;
};

struct cache {
    pthread_mutex_t lock;
    size_t max_bytes, max_entry;
    size_t bytes, entries;
    uint64_t hits, misses;
    struct entry **buckets;
    size_t nbuckets;             /* a power of two */
    struct entry *head, *tail;
};

#define INITIAL_BUCKETS 256u

struct cache *cache_create(size_t max_bytes)
{
    if (max_bytes == 0) return NULL;
    struct cache *c = mem_calloc(1, sizeof *c);
    if (!c) return NULL;
    c->buckets = mem_calloc(INITIAL_BUCKETS, sizeof *c->buckets);
    if (!c->buckets || pthread_mutex_init(&c->lock, NULL) != 0) {
        mem_free(c->buckets);
        mem_free(c);
        return NULL;
    }
    c->nbuckets = INITIAL_BUCKETS;
    c->max_bytes = max_bytes;
    c->max_entry = max_bytes / CACHE_MAX_ENTRY_FRACTION;
    return c;
}

void cache_destroy(struct cache *c)
{
    if (!c) return;
    for (struct entry *e = c->head, *n; e; e = n) {
        n = e->next;
        mem_free(e);
    }
    mem_free(c->buckets);
    pthread_mutex_destroy(&c->lock);
    mem_free(c);
}

size_t cache_max_entry(const struct cache *c) { return c ? c->max_entry : 0; }

/* tests/unit/test_cache.c includes this file with a hash that collides on
 * purpose, to show that entries are told apart by their whole keys */
#ifndef CACHE_HASH
#define CACHE_HASH(key, klen) XXH3_64bits(key, klen)
#endif
static uint64_t hash_key(const void *key, size_t klen) { return CACHE_HASH(key, klen); }

/* ---- under the lock ---------------------------------------------------- */

static struct entry **slot(struct cache *c, uint64_t h) { return &c->buckets[h & (c->nbuckets - 1)]; }

static struct entry *find(struct cache *c, const void *key, size_t klen, uint64_t h)
{
    for (struct entry *e = *slot(c, h); e; e = e->hnext)
        if (e->hash == h && e->klen == klen && !memcmp(e->key, key, klen)) return e;
    return NULL;
}

static void list_unlink(struct cache *c, struct entry *e)
{
    if (e->prev) e->prev->next = e->next;
    else c->head = e->next;
    if (e->next) e->next->prev = e->prev;
    else c->tail = e->prev;
    e->prev = e->next = NULL;
}

static void list_push_front(struct cache *c, struct entry *e)
{
    e->prev = NULL;
    e->next = c->head;
    if (c->head) c->head->prev = e;
    c->head = e;
    if (!c->tail) c->tail = e;
}

/* Takes e out of the table and the list; frees it unless a reader holds it. */
static void evict(struct cache *c, struct entry *e)
{
    struct entry **p = slot(c, e->hash);
    while (*p != e) p = &(*p)->hnext;
    *p = e->hnext;
    list_unlink(c, e);
    c->bytes -= e->size;
    c->entries--;
    if (e->refs) e->dead = true;
    else mem_free(e);
}

/* Doubles the table; on out of memory the chains just grow longer. */
static void grow(struct cache *c)
{
    size_t n = c->nbuckets * 2;
    struct entry **b = mem_calloc(n, sizeof *b);
    if (!b) return;
    for (size_t i = 0; i < c->nbuckets; i++) {
        for (struct entry *e = c->buckets[i], *next; e; e = next) {
            next = e->hnext;
            struct entry **s = &b[e->hash & (n - 1)];
            e->hnext = *s;
            *s = e;
        }
    }
    mem_free(c->buckets);
    c->buckets = b;
    c->nbuckets = n;
}

/* ---- the API ----------------------------------------------------------- */

int cache_get(struct cache *c, const void *key, size_t klen, struct cache_hit *hit)
{
    memset(hit, 0, sizeof *hit);
    if (!c) return -1;
    uint64_t h = hash_key(key, klen);
    pthread_mutex_lock(&c->lock);
    struct entry *e = find(c, key, klen, h);
    if (!e) {
        c->misses++;
        pthread_mutex_unlock(&c->lock);
        return -1;
    }
    list_unlink(c, e);
    list_push_front(c, e);
    e->refs++;
    pthread_mutex_unlock(&c->lock);

    /* the copy, outside the lock: e cannot be freed while refs > 0, and its
     * key and body are never written after it was inserted */
    char *copy = mem_alloc(e->len + 1);
    if (copy) {
        memcpy(copy, e->body, e->len + 1);
        hit->body = copy;
        hit->len = e->len;
        hit->content_type = e->content_type;
    }

    pthread_mutex_lock(&c->lock);
    if (copy) c->hits++;
    else c->misses++;
    bool free_it = --e->refs == 0 && e->dead;
    pthread_mutex_unlock(&c->lock);
    if (free_it) mem_free(e);
    return copy ? 0 : -1;
}

int cache_put(struct cache *c, const void *key, size_t klen, const char *content_type,
              const void *body, size_t len)
{
    if (!c || klen > c->max_entry || len > c->max_entry - klen ||
        klen + len + CACHE_ENTRY_OVERHEAD > c->max_bytes)
        return -1;
    /* one block: the entry, its key, its body and a NUL */
    size_t size = sizeof(struct entry) + klen + len + 1;
    struct entry *e = mem_alloc(size);
    if (!e) return -1;
    memset(e, 0, sizeof *e);
    e->key = (unsigned char *)(e + 1);
    e->body = e->key + klen;
    memcpy(e->key, key, klen);
    if (len) memcpy(e->body, body, len);
    e->body[len] = 0;
    e->klen = klen;
    e->len = len;
    e->size = klen + len + CACHE_ENTRY_OVERHEAD;
    e->content_type = content_type;
    e->hash = hash_key(key, klen);

    pthread_mutex_lock(&c->lock);
    if (find(c, key, klen, e->hash)) {
        /* another thread stored the same answer first */
        pthread_mutex_unlock(&c->lock);
        mem_free(e);
        return 0;
    }
    while (c->tail && c->bytes + e->size > c->max_bytes) evict(c, c->tail);
    if (c->entries >= c->nbuckets) grow(c);
    struct entry **s = slot(c, e->hash);
    e->hnext = *s;
    *s = e;
    list_push_front(c, e);
    c->bytes += e->size;
    c->entries++;
    pthread_mutex_unlock(&c->lock);
    return 0;
}

void cache_stats(struct cache *c, struct cache_stats *out)
{
    memset(out, 0, sizeof *out);
    if (!c) return;
    pthread_mutex_lock(&c->lock);
    out->hits = c->hits;
    out->misses = c->misses;
    out->bytes = c->bytes;
    out->entries = c->entries;
    pthread_mutex_unlock(&c->lock);
}
