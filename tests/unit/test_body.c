/* test_body.c -- the bounded buffer: limits, growth, take, free, allocation failure. */
#include <string.h>

#include "../testhelp.h"
#include "util/alloc.h"
#include "util/body.h"

int main(void)
{
    struct body b;
    body_init(&b, 10);
    check(b.data == NULL && b.len == 0, "a new buffer allocates nothing");
    check(body_append(&b, "hello", 5) == BODY_OK && b.len == 5, "5 bytes fit a limit of 10");
    check(body_append(&b, "world", 5) == BODY_OK && b.len == 10, "exactly the limit fits");
    check(!memcmp(b.data, "helloworld", 10) && b.data[10] == '\0',
          "the bytes are kept in order, NUL-terminated");
    check(body_append(&b, "!", 1) == BODY_TOO_LARGE && b.len == 10,
          "one byte over the limit is TOO_LARGE and changes nothing");
    check(body_append(&b, "", 0) == BODY_OK, "appending nothing at the limit is OK");
    check(b.cap <= 11, "growth never allocates past limit + 1");
    size_t len;
    char *p = body_take(&b, &len);
    check(p && len == 10 && !strcmp(p, "helloworld"), "take hands over the bytes as a C string");
    check(b.data == NULL && b.len == 0 && b.limit == 10, "after take the buffer is empty, limit kept");
    mem_free(p);
    p = body_take(&b, &len);
    check(p == NULL && len == 0, "take of an empty buffer is NULL, length 0");

    body_init(&b, (size_t)1 << 20);
    static char chunk[65536];
    memset(chunk, 'x', sizeof chunk);
    int ok = 1;
    for (int i = 0; i < 1000; i++) ok &= body_append(&b, chunk, 1000) == BODY_OK;
    check(ok && b.len == 1000000, "1000 appends of 1000 bytes grow to 1000000 bytes");
    check(body_append(&b, chunk, 48577) == BODY_TOO_LARGE, "past 1 MiB is refused");
    check(body_append(&b, chunk, 48576) == BODY_OK && b.len == (size_t)1 << 20, "up to 1 MiB exactly fits");
    body_free(&b);
    check(b.data == NULL && b.len == 0, "free empties the buffer");
    body_free(&b);
    check(b.data == NULL && b.len == 0 && b.cap == 0 && b.limit == (size_t)1 << 20,
          "free twice: still empty, limit kept (and no double free: ASan, glibc abort)");
    check(body_append(&b, "ab", 2) == BODY_OK && b.len == 2 && !strcmp(b.data, "ab"),
          "a buffer freed twice takes bytes again");
    body_free(&b);

    body_init(&b, (size_t)-1);
    check(body_append(&b, "a", 1) == BODY_OK, "an unlimited buffer takes bytes");
    check(body_reserve(&b, (size_t)-1, NULL) == NULL, "reserving SIZE_MAX bytes fails cleanly");
    body_free(&b);

    body_init(&b, 100);
    char *w = body_reserve(&b, 20, NULL);
    memcpy(w, "0123456789", 10);
    body_commit(&b, 10);
    check(b.len == 10 && !strcmp(b.data, "0123456789"), "reserve + commit appends what was written");
    body_free(&b);

    body_init(&b, 100);
    mem_fail_after(0);
    check(body_append(&b, "abc", 3) == BODY_NOMEM && b.len == 0 && b.data == NULL,
          "an allocation failure is NOMEM and leaves the buffer empty");
    mem_fail_after(-1);
    check(body_append(&b, "abc", 3) == BODY_OK, "and the next append works");
    body_free(&b);
    return test_report("test_body");
}
