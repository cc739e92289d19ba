/* test_problem.c -- src/scene/problem.c: types and titles by status, the first
 * problem wins, RFC 6901 pointer escaping, and problem_to_json() always
 * producing valid JSON (escapes, UTF-8 passed through, bad bytes replaced). */
#include <cjson/cJSON.h>
#include <string.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "problem.h"

static void test_kinds(void)
{
    static const struct {
        int status;
        const char *type, *title;
    } k[] = {
        {400, "urn:phongd:problem:invalid-json", "Body is not valid JSON"},
        {413, "urn:phongd:problem:body-too-large", NULL},
        {415, "urn:phongd:problem:unsupported-media-type", NULL},
        {422, "urn:phongd:problem:invalid-scene", "Scene breaks the contract"},
        {404, "urn:phongd:problem:not-found", NULL},
        {405, "urn:phongd:problem:method-not-allowed", NULL},
        {503, "urn:phongd:problem:overloaded", NULL},
        {500, "urn:phongd:problem:internal", NULL},
    };
    for (size_t i = 0; i < sizeof k / sizeof k[0]; i++) {
        struct problem p = {0};
        problem_set(&p, k[i].status, "/a", "x %d", 1);
        checkf(p.status == k[i].status && strcmp(p.type, k[i].type) == 0,
               "status %d has type %s (got %s)", k[i].status, k[i].type, p.type);
        checkf(p.title && p.title[0] && (!k[i].title || strcmp(p.title, k[i].title) == 0),
               "status %d has its title (got %s)", k[i].status, p.title);
    }
    struct problem p = {0};
    problem_set(&p, 418, NULL, "teapot");
    check(strcmp(p.type, "about:blank") == 0 && strcmp(p.pointer, "") == 0,
          "an unlisted status is about:blank; a NULL pointer is \"\"");
}

static void test_first_wins(void)
{
    struct problem p = {0};
    problem_set(&p, 422, "/sphere/radius", "expected a number >= %s, found %g", "1e-100", -0.5);
    problem_set(&p, 400, "/other", "later");
    check(p.status == 422 && strcmp(p.pointer, "/sphere/radius") == 0 &&
              strcmp(p.detail, "expected a number >= 1e-100, found -0.5") == 0,
          "the first problem is kept, formatted printf-style");
    struct problem before = p;
    problem_set(NULL, 400, "", "no crash on NULL");
    /* reached only if it did not crash; the problem already set is untouched */
    check(memcmp(&before, &p, sizeof p) == 0,
          "problem_set(NULL, ...) returns without crashing and changes no other problem");
}

static void test_truncation(void)
{
    struct problem p = {0};
    char big[3000];
    /* 1021 ASCII bytes then a 3-byte character that does not fit in 1023 */
    memset(big, 'a', 1021);
    strcpy(big + 1021, "\xE2\x82\xAC tail");
    problem_set(&p, 422, "", "%s", big);
    check(strlen(p.detail) == 1021, "a detail too long is cut before a split character");
    char ptr[5000];
    memset(ptr, 'b', sizeof ptr - 1);
    ptr[sizeof ptr - 1] = '\0';
    struct problem q = {0};
    problem_set(&q, 422, ptr, "x");
    check(strlen(q.pointer) == sizeof q.pointer - 1, "an over-long pointer is bounded");
}

static void test_pointer_push(void)
{
    char buf[64] = "";
    check(problem_pointer_push(buf, sizeof buf, "lights") == 0 && strcmp(buf, "/lights") == 0,
          "push appends /token");
    check(problem_pointer_push(buf, sizeof buf, "2") == 0 && strcmp(buf, "/lights/2") == 0,
          "push appends an index");
    char e[64] = "";
    problem_pointer_push(e, sizeof e, "a~b/c");
    check(strcmp(e, "/a~0b~1c") == 0, "~ is escaped as ~0 and / as ~1 (RFC 6901)");
    char t[64] = "";
    problem_pointer_push(t, sizeof t, "~1");
    check(strcmp(t, "/~01") == 0, "\"~1\" escapes to \"~01\", not back to /");
    char z[64] = "/x";
    check(problem_pointer_push(z, sizeof z, "") == 0 && strcmp(z, "/x/") == 0,
          "an empty key is the token \"\"");
    char s[8] = "/ab";
    check(problem_pointer_push(s, sizeof s, "cdef") == -1 && strcmp(s, "/ab") == 0,
          "a token that does not fit returns -1 and leaves the buffer unchanged");
    check(problem_pointer_push(s, sizeof s, "cde") == 0 && strcmp(s, "/ab/cde") == 0,
          "a token that fits exactly is appended");
    char s2[8] = "/ab";
    check(problem_pointer_push(s2, sizeof s2, "~~") == -1 &&
              problem_pointer_push(s2, sizeof s2, "~") == 0 && strcmp(s2, "/ab/~0") == 0,
          "escaping counts towards the size");
}

static cJSON *roundtrip(const struct problem *p, size_t *len, char **out)
{
    *out = problem_to_json(p, len);
    if (!*out) return NULL;
    return cJSON_ParseWithLength(*out, *len);
}

static void test_to_json(void)
{
    struct problem p = {0};
    problem_set(&p, 422, "/a~0b/\xC3\xA9",
                "quote \" backslash \\ newline \n tab \t ctl \x01 "
                "del \x7F euro \xE2\x82\xAC");
    size_t len = 0;
    char *j;
    cJSON *o = roundtrip(&p, &len, &j);
    check(o != NULL, "problem_to_json is valid JSON with quotes, backslashes and control chars");
    check(j && strlen(j) == len, "the length returned is the string's");
    if (o) {
        const cJSON *d = cJSON_GetObjectItemCaseSensitive(o, "detail");
        const cJSON *pt = cJSON_GetObjectItemCaseSensitive(o, "pointer");
        const cJSON *st = cJSON_GetObjectItemCaseSensitive(o, "status");
        const cJSON *ty = cJSON_GetObjectItemCaseSensitive(o, "type");
        const cJSON *ti = cJSON_GetObjectItemCaseSensitive(o, "title");
        check(cJSON_IsString(d) && strcmp(d->valuestring, p.detail) == 0,
              "the detail reads back unchanged");
        check(cJSON_IsString(pt) && strcmp(pt->valuestring, "/a~0b/\xC3\xA9") == 0,
              "the pointer reads back unchanged");
        check(cJSON_IsNumber(st) && st->valueint == 422, "status is the number 422");
        check(cJSON_IsString(ty) &&
                  strcmp(ty->valuestring, "urn:phongd:problem:invalid-scene") == 0,
              "type is the URN");
        check(cJSON_IsString(ti) && strcmp(ti->valuestring, "Scene breaks the contract") == 0,
              "title is the 422 title");
        check(cJSON_GetArraySize(o) == 5, "exactly five members");
    }
    check(j && strstr(j, "\\u0001") && strstr(j, "\\n") && strstr(j, "\\t") && strstr(j, "\\\"") &&
              strstr(j, "\\\\"),
          "control characters, quotes and backslashes are escaped");
    check(j && strstr(j, "\xE2\x82\xAC") != NULL, "non-ASCII UTF-8 passes through as is");
    cJSON_Delete(o);
    mem_free(j);

    struct problem b = {0};
    problem_set(&b, 400, "", "bad byte \xFF here \xC0\xAF and \xED\xA0\x80");
    o = roundtrip(&b, &len, &j);
    check(o != NULL && j && strstr(j, "\xEF\xBF\xBD") && !strchr(j, '\xFF'),
          "invalid UTF-8 in a detail becomes U+FFFD: the body stays valid JSON");
    cJSON_Delete(o);
    mem_free(j);

    struct problem e = {0};
    problem_set(&e, 404, "", "%s", "");
    o = roundtrip(&e, &len, &j);
    check(o != NULL && j && strstr(j, "\"pointer\":\"\""), "an empty pointer is the member \"\"");
    cJSON_Delete(o);
    mem_free(j);

    mem_fail_after(0);
    j = problem_to_json(&p, &len);
    mem_fail_after(-1);
    check(j == NULL, "out of memory: problem_to_json returns NULL");
}

int main(void)
{
    test_kinds();
    test_first_wins();
    test_truncation();
    test_pointer_push();
    test_to_json();
    return test_report("test_problem");
}
