/* problem.c -- RFC 9457 problem details (see problem.h).
 *
 * The type URI and the title follow from the status alone, so every layer
 * that reports a 422 reports the same kind; the detail is the only free text.
 * problem_to_json() escapes by hand: the body must be valid JSON whatever the
 * detail holds (quotes, control characters, a key the user sent), and it must
 * not depend on cJSON's allocator hooks.
 */
#include "problem.h"

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "util/alloc.h"

struct problem_kind {
    int status;
    const char *type;
    const char *title;
};

static const struct problem_kind kinds[] = {
    {400, "urn:phongd:problem:invalid-json", "Body is not valid JSON"},
    {401, "urn:phongd:problem:unauthorized", "Unauthorized"},
    {404, "urn:phongd:problem:not-found", "Not found"},
    {405, "urn:phongd:problem:method-not-allowed", "Method not allowed"},
    {408, "urn:phongd:problem:request-timeout", "Request timeout"},
    {413, "urn:phongd:problem:body-too-large", "Body is too large"},
    {414, "urn:phongd:problem:uri-too-long", "URI is too long"},
    {415, "urn:phongd:problem:unsupported-media-type", "Unsupported media type"},
    {422, "urn:phongd:problem:invalid-scene", "Scene breaks the contract"},
    {429, "urn:phongd:problem:too-many-failures", "Too many failed requests"},
    {500, "urn:phongd:problem:internal", "Internal server error"},
    {503, "urn:phongd:problem:overloaded", "Server is overloaded"},
};

/* Length of the longest prefix of s[0..n) that is whole UTF-8 sequences:
 * truncating a buffer must never leave half a character behind. */
static size_t utf8_whole_prefix(const char *s, size_t n)
{
    size_t i = n;
    while (i > 0 && n - i < 3 && (((unsigned char)s[i - 1]) & 0xC0) == 0x80)
        i--;
    if (i == 0) return n;
    unsigned char lead = (unsigned char)s[i - 1];
    size_t need = lead >= 0xF0 ? 4 : lead >= 0xE0 ? 3 : lead >= 0xC0 ? 2 : 1;
    return n - (i - 1) < need ? i - 1 : n;
}

void problem_set(struct problem *p, int status, const char *pointer, const char *fmt, ...)
{
    if (!p || p->status != 0) return;
    p->status = status;
    p->type = "about:blank";
    p->title = "Error";
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++) {
        if (kinds[i].status == status) {
            p->type = kinds[i].type;
            p->title = kinds[i].title;
            break;
        }
    }
    const char *ptr = pointer ? pointer : "";
    size_t n = strlen(ptr);
    if (n >= sizeof p->pointer) n = utf8_whole_prefix(ptr, sizeof p->pointer - 1);
    memcpy(p->pointer, ptr, n);
    p->pointer[n] = '\0';

    va_list ap;
    va_start(ap, fmt);
    int w = vsnprintf(p->detail, sizeof p->detail, fmt, ap);
    va_end(ap);
    if (w < 0) {
        p->detail[0] = '\0';
    } else if ((size_t)w >= sizeof p->detail) {
        size_t k = utf8_whole_prefix(p->detail, sizeof p->detail - 1);
        p->detail[k] = '\0';
    }
}

int problem_pointer_push(char *buf, size_t size, const char *token)
{
    size_t len = strlen(buf);
    size_t need = 1; /* the '/' */
    for (const char *t = token; *t; t++)
        need += (*t == '~' || *t == '/') ? 2 : 1;
    if (len + need + 1 > size) return -1;
    char *o = buf + len;
    *o++ = '/';
    for (const char *t = token; *t; t++) {
        if (*t == '~') {
            *o++ = '~';
            *o++ = '0';
        } else if (*t == '/') {
            *o++ = '~';
            *o++ = '1';
        } else {
            *o++ = *t;
        }
    }
    *o = '\0';
    return 0;
}

/* A tiny growable string for the JSON body. */
struct sbuf {
    char *p;
    size_t len, cap;
    int oom;
};

static void sb_put(struct sbuf *b, const char *s, size_t n)
{
    if (b->oom) return;
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 256;
        while (cap < b->len + n + 1)
            cap *= 2;
        char *q = mem_realloc(b->p, cap);
        if (!q) {
            b->oom = 1;
            return;
        }
        b->p = q;
        b->cap = cap;
    }
    memcpy(b->p + b->len, s, n);
    b->len += n;
    b->p[b->len] = '\0';
}

static void sb_puts(struct sbuf *b, const char *s) { sb_put(b, s, strlen(s)); }

/* Decodes one UTF-8 sequence at s (n bytes left); returns its length, or 0
 * when it is not a valid, shortest-form, non-surrogate sequence. */
static size_t utf8_seq(const unsigned char *s, size_t n)
{
    unsigned char c = s[0];
    if (c < 0x80) return 1;
    size_t len;
    uint32_t cp, min;
    if (c >= 0xC2 && c <= 0xDF) {
        len = 2, cp = c & 0x1F, min = 0x80;
    } else if (c >= 0xE0 && c <= 0xEF) {
        len = 3, cp = c & 0x0F, min = 0x800;
    } else if (c >= 0xF0 && c <= 0xF4) {
        len = 4, cp = c & 0x07, min = 0x10000;
    } else {
        return 0;
    }
    if (n < len) return 0;
    for (size_t i = 1; i < len; i++) {
        if ((s[i] & 0xC0) != 0x80) return 0;
        cp = (cp << 6) | (s[i] & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
    return len;
}

/* Appends s as a JSON string literal: quotes, backslashes and control
 * characters escaped, valid UTF-8 passed through, any invalid byte replaced
 * by U+FFFD so the body stays valid JSON whatever the caller put in. */
static void sb_json_string(struct sbuf *b, const char *s)
{
    const unsigned char *u = (const unsigned char *)s;
    size_t n = strlen(s);
    sb_put(b, "\"", 1);
    for (size_t i = 0; i < n;) {
        unsigned char c = u[i];
        if (c == '"' || c == '\\') {
            char e[2] = {'\\', (char)c};
            sb_put(b, e, 2);
            i++;
        } else if (c < 0x20) {
            char e[8];
            switch (c) {
            case '\n':
                sb_puts(b, "\\n");
                break;
            case '\r':
                sb_puts(b, "\\r");
                break;
            case '\t':
                sb_puts(b, "\\t");
                break;
            case '\b':
                sb_puts(b, "\\b");
                break;
            case '\f':
                sb_puts(b, "\\f");
                break;
            default:
                snprintf(e, sizeof e, "\\u%04x", c);
                sb_puts(b, e);
            }
            i++;
        } else if (c < 0x80) {
            sb_put(b, (const char *)u + i, 1);
            i++;
        } else {
            size_t k = utf8_seq(u + i, n - i);
            if (k == 0) {
                sb_puts(b, "\xEF\xBF\xBD");
                i++;
            } else {
                sb_put(b, (const char *)u + i, k);
                i += k;
            }
        }
    }
    sb_put(b, "\"", 1);
}

char *problem_to_json(const struct problem *p, size_t *len)
{
    struct sbuf b = {0};
    char num[32];
    snprintf(num, sizeof num, "%d", p->status);
    sb_puts(&b, "{\"type\":");
    sb_json_string(&b, p->type ? p->type : "about:blank");
    sb_puts(&b, ",\"title\":");
    sb_json_string(&b, p->title ? p->title : "Error");
    sb_puts(&b, ",\"status\":");
    sb_puts(&b, num);
    sb_puts(&b, ",\"detail\":");
    sb_json_string(&b, p->detail);
    sb_puts(&b, ",\"pointer\":");
    sb_json_string(&b, p->pointer);
    sb_puts(&b, "}");
    if (b.oom) {
        mem_free(b.p);
        return NULL;
    }
    if (len) *len = b.len;
    return b.p;
}
