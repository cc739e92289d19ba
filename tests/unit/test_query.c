/* test_query.c -- src/service/query.c: base64url (RFC 4648 §5 and its test
 * vectors), padding optional but exact, the query's one parameter, each
 * refusal a 400 naming what was wrong. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../testhelp.h"
#include "service/query.h"
#include "util/alloc.h"

static int dec(const char *in, const char *want, size_t want_len)
{
    unsigned char out[256];
    size_t n = 0, bad = 99;
    int r = query_base64url_decode(in, strlen(in), out, &n, &bad);
    if (!want) return r == -1;
    return r == 0 && n == want_len && !memcmp(out, want, n);
}

static size_t bad_at(const char *in)
{
    unsigned char out[256];
    size_t n = 0, bad = 9999;
    if (query_base64url_decode(in, strlen(in), out, &n, &bad) == 0) return 9998;
    return bad;
}

/* query_scene's status and decoded bytes */
static int scene(const char *q, const char *want, int status, const char *frag)
{
    char *json = NULL;
    size_t len = 0;
    struct problem pb = {0};
    int r = query_scene(q, 1000, &json, &len, &pb);
    int ok;
    if (!status) {
        ok = r == 0 && json && len == strlen(want) && !memcmp(json, want, len) && json[len] == 0;
    } else {
        ok = r == -1 && json == NULL && pb.status == status && !strcmp(pb.pointer, "") &&
             (!frag || strstr(pb.detail, frag));
        if (status == 400) ok = ok && !strcmp(pb.type, QUERY_PROBLEM_TYPE);
    }
    if (!ok) printf("# %s: r %d status %d detail %s\n", q ? q : "(null)", r, pb.status, pb.detail);
    mem_free(json);
    return ok;
}

int main(void)
{
    /* RFC 4648 §10 test vectors, padded and unpadded */
    check(dec("", "", 0), "the empty string decodes to nothing");
    check(dec("Zg==", "f", 1) && dec("Zg", "f", 1), "Zg== and Zg are f");
    check(dec("Zm8=", "fo", 2) && dec("Zm8", "fo", 2), "Zm8= and Zm8 are fo");
    check(dec("Zm9v", "foo", 3), "Zm9v is foo");
    check(dec("Zm9vYg==", "foob", 4) && dec("Zm9vYg", "foob", 4), "Zm9vYg(==) is foob");
    check(dec("Zm9vYmE=", "fooba", 5) && dec("Zm9vYmE", "fooba", 5), "Zm9vYmE(=) is fooba");
    check(dec("Zm9vYmFy", "foobar", 6), "Zm9vYmFy is foobar");
    /* the URL alphabet: 0xfb 0xff is "-_8" in base64url, "+/8" in base64 */
    check(dec("-_8", "\xfb\xff", 2), "- and _ are 62 and 63");
    check(dec("+/8", NULL, 0), "standard base64's + and / are refused");
    check(bad_at("ab+c") == 2, "the offset of the first bad character is reported");
    check(dec("Zm9v Yg", NULL, 0) && bad_at("Zm9v Yg") == 4, "whitespace is refused (Nettle would skip it)");
    check(dec("Zm9vY", NULL, 0), "a length of 4n+1 encodes nothing");
    check(dec("Zg=", NULL, 0) && dec("Zg===", NULL, 0), "padding of the wrong length is refused");
    check(dec("Zm9v=", NULL, 0) && dec("Zm9v====", NULL, 0), "padding after a whole quantum is refused");
    check(dec("Zg==Zg==", NULL, 0), "data after padding is refused");
    check(dec("Zh==", NULL, 0) && dec("Zh", NULL, 0), "stray bits in the last character are refused");
    check(dec("=", NULL, 0) && dec("==", NULL, 0), "padding alone is refused");
    /* all 256 byte values round-trip through Python's encoding of them */
    {
        static const char all[] =
            "AAECAwQFBgcICQoLDA0ODxAREhMUFRYXGBkaGxwdHh8gISIjJCUmJygpKissLS4vMDEyMzQ1Njc4OTo7PD0-"
            "P0BBQkNERUZHSElKS0xNTk9QUVJTVFVWV1hZWltcXV5fYGFiY2RlZmdoaWprbG1ub3BxcnN0dXZ3eHl6e3x9"
            "fn-AgYKDhIWGh4iJiouMjY6PkJGSk5SVlpeYmZqbnJ2en6ChoqOkpaanqKmqq6ytrq-wsbKztLW2t7i5uru8"
            "vb6_wMHCw8TFxsfIycrLzM3Oz9DR0tPU1dbX2Nna29zd3t_g4eLj5OXm5-jp6uvs7e7v8PHy8_T19vf4-fr7"
            "_P3-_w";
        unsigned char out[300];
        size_t n = 0, bad = 0;
        int r = query_base64url_decode(all, strlen(all), out, &n, &bad);
        int ok = r == 0 && n == 256;
        for (size_t i = 0; ok && i < 256; i++) ok = out[i] == i;
        check(ok, "every byte value decodes (RFC 4648 §5 alphabet, unpadded)");
    }

    /* the query */
    check(scene("scene=eyJzcGhlcmUiOnt9fQ", "{\"sphere\":{}}", 0, NULL), "scene= holds the JSON, unpadded");
    check(scene("scene=eyJzcGhlcmUiOnt9fQ==", "{\"sphere\":{}}", 0, NULL), "padded");
    check(scene("scene=eyJzcGhlcmUiOnt9fQ%3D%3D", "{\"sphere\":{}}", 0, NULL), "padding percent-escaped");
    check(scene("sc%65ne=eyJzcGhlcmUiOnt9fQ", "{\"sphere\":{}}", 0, NULL), "an escaped name");
    check(scene("&scene=eyJzcGhlcmUiOnt9fQ&", "{\"sphere\":{}}", 0, NULL), "empty parameters are ignored");
    check(scene(NULL, NULL, 400, "no query"), "no query is 400");
    check(scene("", NULL, 400, "no query"), "an empty query is 400");
    check(scene("x=1", NULL, 400, "unknown query parameter \"x\""), "an unknown parameter is 400, named");
    check(scene("scene=eyJzcGhlcmUiOnt9fQ&v=2", NULL, 400, "\"v\""), "an extra parameter is 400");
    check(scene("scene=Zm9v&scene=Zm9v", NULL, 400, "found two"), "scene twice is 400");
    check(scene("scene=", NULL, 400, "empty"), "an empty scene is 400");
    check(scene("scene", NULL, 400, "empty"), "scene without = is 400");
    check(scene("scene=eyJzcGhlcmUiOnt9fQ+", NULL, 400, "'+' at offset 18"), "a + is 400 with its offset");
    check(scene("scene=eyJzc%2BGhl", NULL, 400, "'+' at offset 5"), "an escaped + too");
    check(scene("scene=%zz", NULL, 400, "'%' at offset 0"), "a broken escape is refused as a character");
    check(scene("scene=Zm9vY", NULL, 400, "a length no encoding has"), "a length of 4n+1 is 400");
    {
        /* 1500 bytes of JSON: over a max_body of 1000 */
        char q[2100] = "scene=";
        size_t n = strlen(q);
        for (int i = 0; i < 2000; i++) q[n++] = 'A';
        q[n] = 0;
        check(scene(q, NULL, 414, "at most 1000 bytes"), "a scene over the body limit is 414");
    }
    {
        char *json = NULL;
        size_t len = 0;
        int fails = 0;
        for (long k = 0; k < 5; k++) {
            struct problem pb = {0};
            mem_fail_after(k);
            int r = query_scene("scene=Zm9v", 1000, &json, &len, &pb);
            mem_fail_after(-1);
            if (r == 0) {
                mem_free(json);
                break;
            }
            if (pb.status == 500 && json == NULL) fails++;
        }
        check(fails == 2, "each of its two allocations failing is a 500, then it decodes");
    }
    return test_report("test_query");
}
