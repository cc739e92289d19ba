/* query.c -- `scene=` out of a query string, base64url through Nettle (see query.h). */
#include "service/query.h"

#include <nettle/base64.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "util/alloc.h"

/* A 400 here is about the URL, not about a body's JSON: its own kind. */
static void bad_query(struct problem *pb)
{
    if (pb->status == 400) {
        pb->type = QUERY_PROBLEM_TYPE;
        pb->title = QUERY_PROBLEM_TITLE;
    }
}

static bool b64url_char(unsigned char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
           c == '-' || c == '_';
}

int query_base64url_decode(const char *in, size_t n, unsigned char *out, size_t *outlen,
                           size_t *bad_at)
{
    *outlen = 0;
    /* the alphabet first: Nettle skips whitespace, a URL parameter must not */
    size_t data = 0;
    while (data < n && b64url_char((unsigned char)in[data])) data++;
    size_t pad = 0;
    while (data + pad < n && in[data + pad] == '=') pad++;
    if (data + pad < n) {
        *bad_at = data + pad;
        return -1;
    }
    /* padding: none, or exactly what makes the length a multiple of 4 */
    if (data % 4 == 1) {
        *bad_at = n; /* the length: one character alone encodes no byte */
        return -1;
    }
    size_t need = (4 - data % 4) % 4;
    if (pad && pad != need) {
        *bad_at = data + (pad < need ? pad : need);
        return -1;
    }
    struct base64_decode_ctx ctx;
    base64url_decode_init(&ctx);
    size_t got = BASE64_DECODE_LENGTH(data);
    if (!base64_decode_update(&ctx, &got, out, data, in)) {
        *bad_at = 0;
        return -1;
    }
    static const char padding[] = "==";
    size_t more = BASE64_DECODE_LENGTH(need);
    if (need && !base64_decode_update(&ctx, &more, out + got, need, padding)) {
        /* the last character carries bits the length leaves no room for */
        *bad_at = data - 1;
        return -1;
    }
    if (!need) more = 0;
    if (!base64_decode_final(&ctx)) {
        *bad_at = n;
        return -1;
    }
    *outlen = got + more;
    return 0;
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Undoes %XX escapes of n bytes at s into out (room for n bytes); returns
 * the decoded length. A '%' not followed by two hex digits stays as it is
 * (it is then refused as a base64url character, with its position). */
static size_t unescape(const char *s, size_t n, char *out)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        int h, l;
        if (s[i] == '%' && i + 2 < n && (h = hexval((unsigned char)s[i + 1])) >= 0 &&
            (l = hexval((unsigned char)s[i + 2])) >= 0) {
            out[k++] = (char)(h * 16 + l);
            i += 2;
        } else {
            out[k++] = s[i];
        }
    }
    return k;
}

/* A printable copy of at most 40 bytes of s, for a detail sentence. */
static void clip(const char *s, size_t n, char *out, size_t size)
{
    size_t k = 0;
    for (size_t i = 0; i < n && k + 4 < size && i < 40; i++) {
        unsigned char c = (unsigned char)s[i];
        out[k++] = c >= 0x20 && c < 0x7f && c != '"' && c != '\\' ? (char)c : '?';
    }
    if (n > 40 && k + 4 <= size) {
        memcpy(out + k, "...", 3);
        k += 3;
    }
    out[k] = '\0';
}

/* The value of the one query parameter `scene` (still percent-encoded):
 * 0 with *val, *vlen, or -1 with the 400 (no scene, two, another name). */
static int find_scene_param(const char *query, const char **valp, size_t *vlenp, struct problem *pb)
{
    const char *q = query ? query : "";
    const char *val = NULL;
    size_t vlen = 0;
    for (const char *p = q; *p;) {
        size_t n = strcspn(p, "&");
        if (n) {
            size_t klen = strcspn(p, "=");
            if (klen > n) klen = n;
            char name[16];
            size_t nlen = klen < sizeof name ? unescape(p, klen, name) : sizeof name;
            if (nlen == 5 && !memcmp(name, "scene", 5)) {
                if (val) {
                    problem_set(pb, 400, "",
                                "expected one scene query parameter, found two: send the scene "
                                "once");
                    return -1;
                }
                val = klen < n ? p + klen + 1 : p + n;
                vlen = klen < n ? n - klen - 1 : 0;
            } else {
                char shown[64];
                clip(p, klen, shown, sizeof shown);
                problem_set(pb, 400, "",
                            "unknown query parameter \"%s\": the only one is scene (the scene's "
                            "JSON, base64url)",
                            shown);
                return -1;
            }
        }
        p += n;
        if (*p == '&') p++;
    }
    if (!val) {
        problem_set(pb, 400, "",
                    "expected the query parameter scene (the scene's JSON, base64url), found %s",
                    *q ? "none named scene" : "no query");
        return -1;
    }
    *valp = val;
    *vlenp = vlen;
    return 0;
}

/* The scene parameter's value unescaped and base64url-decoded into *json
 * (*len bytes, NUL-terminated): 0, or -1 with the problem (400, 414 over
 * max_body, 500 out of memory). */
static int decode_scene(const char *val, size_t vlen, size_t max_body, char **json, size_t *len,
                        struct problem *pb)
{
    char *raw = mem_alloc(vlen + 1);
    if (!raw) {
        problem_set(pb, 500, "", "out of memory while reading the scene parameter");
        return -1;
    }
    size_t rlen = unescape(val, vlen, raw);
    if (rlen == 0) {
        mem_free(raw);
        problem_set(pb, 400, "", "expected the scene's JSON in base64url, found an empty scene");
        return -1;
    }
    /* the decoded size is known before decoding: refuse what max_body would */
    size_t out_max = rlen / 4 * 3 + 3;
    unsigned char *out = mem_alloc(out_max + 1);
    if (!out) {
        mem_free(raw);
        problem_set(pb, 500, "", "out of memory while decoding the scene parameter");
        return -1;
    }
    size_t olen = 0, bad = 0;
    if (query_base64url_decode(raw, rlen, out, &olen, &bad) != 0) {
        char shown[64];
        if (bad < rlen) {
            clip(raw + bad, 1, shown, sizeof shown);
            problem_set(pb, 400, "",
                        "expected the scene in base64url (RFC 4648 section 5: A-Z a-z 0-9 - _, "
                        "'=' padding optional), found '%s' at offset %zu of the decoded "
                        "parameter",
                        shown, bad);
        } else {
            problem_set(pb, 400, "",
                        "expected the scene in base64url (RFC 4648 section 5), found %zu "
                        "characters, a length no encoding has",
                        rlen);
        }
        mem_free(raw);
        mem_free(out);
        return -1;
    }
    mem_free(raw);
    if (olen > max_body) {
        mem_free(out);
        problem_set(pb, 414, "",
                    "expected a scene of at most %zu bytes (this server's body limit), found %zu",
                    max_body, olen);
        return -1;
    }
    out[olen] = 0;
    *json = (char *)out;
    *len = olen;
    return 0;
}

static int read_scene(const char *query, size_t max_body, char **json, size_t *len,
                      struct problem *pb)
{
    *json = NULL;
    *len = 0;
    const char *val = NULL;
    size_t vlen = 0;
    if (find_scene_param(query, &val, &vlen, pb) != 0) return -1;
    return decode_scene(val, vlen, max_body, json, len, pb);
}

int query_scene(const char *query, size_t max_body, char **json, size_t *len, struct problem *pb)
{
    if (read_scene(query, max_body, json, len, pb) == 0) return 0;
    bad_query(pb);
    return -1;
}
