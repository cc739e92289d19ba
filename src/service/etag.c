/* etag.c -- XXH3-128 over the version and scene_canonical(); If-None-Match (see etag.h). */
#include "service/etag.h"

#include <stdio.h>
#include <string.h>

#define XXH_STATIC_LINKING_ONLY /* XXH3_state_t on the stack: no allocation */
#include <xxhash.h>

struct feed {
    XXH3_state_t st;
    struct body *key; /* NULL once the key is given up */
};

static void sink(void *cls, const void *bytes, size_t len)
{
    struct feed *f = cls;
    XXH3_128bits_update(&f->st, bytes, len);
    if (f->key && body_append(f->key, bytes, len) != BODY_OK) {
        body_free(f->key);
        f->key = NULL;
    }
}

bool etag_scene(const struct scene *sc, enum scene_endpoint endpoint, const char *version,
                char tag[ETAG_SIZE], struct body *key)
{
    struct feed f;
    XXH3_128bits_reset(&f.st);
    f.key = key;
    /* the version first, with its NUL: "1.1" + form never equals "1.1x" + form' */
    const char *v = version ? version : "";
    XXH3_128bits_update(&f.st, v, strlen(v) + 1);
    scene_canonical(sc, endpoint, sink, &f);
    XXH128_hash_t h = XXH3_128bits_digest(&f.st);
    snprintf(tag, ETAG_SIZE, "\"%016llx%016llx\"", (unsigned long long)h.high64,
             (unsigned long long)h.low64);
    return f.key != NULL;
}

static const char *skip_ows(const char *p)
{
    while (*p == ' ' || *p == '\t') p++;
    return p;
}

bool etag_none_match(const char *v, const char *tag)
{
    if (!v || !tag) return false;
    size_t tlen = strlen(tag);
    const char *p = skip_ows(v);
    if (*p == '*') return *skip_ows(p + 1) == '\0';
    /* #entity-tag: [ "W/" ] DQUOTE *etagc DQUOTE, separated by commas (empty
     * elements allowed, RFC 9110 §5.6.1) */
    for (;;) {
        p = skip_ows(p);
        if (*p == ',') {
            p++;
            continue;
        }
        if (*p == '\0') return false;
        if (p[0] == 'W' && p[1] == '/') p += 2;
        if (*p != '"') return false;
        const char *end = strchr(p + 1, '"');
        if (!end) return false;
        size_t n = (size_t)(end - p) + 1;
        if (n == tlen && !memcmp(p, tag, n)) return true;
        p = skip_ows(end + 1);
        if (*p != ',' && *p != '\0') return false;
    }
}
