/* test_auth.c -- src/service/auth.c: the token file and the Bearer check. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "../testhelp.h"
#include "service/auth.h"

/* tokens of AUTH_TOKEN_MIN characters and more */
#define A "alpha-0123456789abcdef0123456789ab"
#define B "beta-2-0123456789abcdef0123456789"
#define G "gamma-0123456789abcdef0123456789ab"
#define D "delta-0123456789abcdef0123456789ab"

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    fputs(text, f);
    fclose(f);
}

int main(void)
{
    char path[] = "/tmp/test_auth_XXXXXX";
    int fd = mkstemp(path);
    close(fd);
    char err[256];
    write_file(path, "# comment\n\n" A "\n  " B "  \r\n" G);
    struct auth *a = auth_load(path, err, sizeof err);
    check(a != NULL, "a file of three tokens, a comment, a blank line and a CRLF loads");
    check(auth_check(a, "Bearer " A) && auth_check(a, "Bearer " B) &&
              auth_check(a, "Bearer " G),
          "each token is accepted (spaces and CR around it dropped, no final newline needed)");
    check(auth_check(a, "bearer " A) && auth_check(a, "BEARER  " A " "),
          "the scheme is case-insensitive; spaces around the token are allowed");
    check(!auth_check(a, NULL) && !auth_check(a, "") && !auth_check(a, "Bearer") &&
              !auth_check(a, "Bearer ") && !auth_check(a, A) && !auth_check(a, "Basic " A) &&
              !auth_check(a, "Bearer" A),
          "no header, no token, no or another scheme: refused");
    check(!auth_check(a, "Bearer alpha-0123456789abcdef0123456789a") &&
              !auth_check(a, "Bearer " A "b") && !auth_check(a, "Bearer Alpha-0123456789abcdef0123456789ab") &&
              !auth_check(a, "Bearer # comment") && !auth_check(a, "Bearer beta-2"),
          "a prefix, an extension, another case, the comment: refused");
    char longt[AUTH_TOKEN_MAX + 20];
    memcpy(longt, "Bearer ", 7);
    memset(longt + 7, 'a', AUTH_TOKEN_MAX + 5);
    longt[7 + AUTH_TOKEN_MAX + 5] = '\0';
    check(!auth_check(a, longt), "a presented token longer than any accepted one: refused");

    /* reload */
    write_file(path, D "\n");
    check(auth_reload(a, err, sizeof err) == 1 && auth_check(a, "Bearer " D) &&
              !auth_check(a, "Bearer " A),
          "reload: the new token in, the old ones out");
    write_file(path, "two words 0123456789abcdef0123456789\n");
    check(auth_reload(a, err, sizeof err) == -1 && strstr(err, "line 1") && !strstr(err, "two words") &&
              auth_check(a, "Bearer " D),
          "a bad file on reload: -1, the line named (not its content), the old tokens kept");
    /* issue 22: a NUL, a short token, a long line refuse the file; the old tokens stay */
    FILE *f = fopen(path, "wb");
    static const char nul_line[] = "abc\0defghij0123456789abcdef0123456789\n";
    fwrite(nul_line, 1, sizeof nul_line - 1, f);
    fclose(f);
    check(auth_reload(a, err, sizeof err) == -1 && strstr(err, "NUL") && auth_check(a, "Bearer " D) &&
              !auth_check(a, "Bearer abc"),
          "a NUL byte refuses the file (not the token before it), the old tokens kept");
    write_file(path, "short-token-of-31-chars-0123456\n");
    check(auth_reload(a, err, sizeof err) == -1 && strstr(err, "line 1") && auth_check(a, "Bearer " D),
          "a token of AUTH_TOKEN_MIN - 1 characters refuses the file");
    write_file(path, "# a comment\nshort-token-of-32-chars-01234567\n");
    check(auth_reload(a, err, sizeof err) == 1 && auth_check(a, "Bearer short-token-of-32-chars-01234567"),
          "a token of AUTH_TOKEN_MIN characters loads");
    write_file(path, "");
    check(auth_reload(a, err, sizeof err) == 0 && !auth_check(a, "Bearer " D),
          "an empty file refuses everyone");
    /* a token of exactly the maximum length */
    char maxt[AUTH_TOKEN_MAX + 2];
    memset(maxt, 'z', AUTH_TOKEN_MAX);
    maxt[AUTH_TOKEN_MAX] = '\n';
    maxt[AUTH_TOKEN_MAX + 1] = '\0';
    write_file(path, maxt);
    longt[7 + AUTH_TOKEN_MAX] = '\0';
    memset(longt + 7, 'z', AUTH_TOKEN_MAX);
    check(auth_reload(a, err, sizeof err) == 1 && auth_check(a, longt),
          "a token of AUTH_TOKEN_MAX bytes works");
    auth_free(a);
    unlink(path);
    check(auth_load(path, err, sizeof err) == NULL && strstr(err, path),
          "a missing file: NULL, the message names it");
    char over[AUTH_TOKEN_MAX + 3];
    memset(over, 'y', AUTH_TOKEN_MAX + 1);
    over[AUTH_TOKEN_MAX + 1] = '\n';
    over[AUTH_TOKEN_MAX + 2] = '\0';
    write_file(path, over);
    check(auth_load(path, err, sizeof err) == NULL && strstr(err, "longer than"),
          "a line over AUTH_TOKEN_MAX bytes refuses the file");
    unlink(path);

    /* the limiter of repeated failures */
    struct sockaddr_in one = {0}, two = {0};
    one.sin_family = two.sin_family = AF_INET;
    inet_pton(AF_INET, "192.0.2.1", &one.sin_addr);
    inet_pton(AF_INET, "192.0.2.2", &two.sin_addr);
    const struct sockaddr *p1 = (const struct sockaddr *)&one, *p2 = (const struct sockaddr *)&two;
    struct auth_limiter *l = auth_limiter_create(3);
    check(l != NULL && auth_limiter_create(0) == NULL, "a limiter of 3; 0 is no limiter (NULL)");
    double t = 1000.0;
    check(auth_failed(l, p1, t) == 0 && auth_failed(l, p1, t + 1) == 0 && !auth_limited(l, p1, t + 1),
          "two failures: not limited");
    double left = auth_failed(l, p1, t + 2);
    check(left > 57 && left <= 58 && auth_limited(l, p1, t + 3) && !auth_limited(l, p2, t + 3),
          "the third failure limits that address (for the rest of its minute), not another");
    check(auth_retry_after(l, p1, t + 30) > 29 && auth_limited(l, p1, t + 59.9) &&
              !auth_limited(l, p1, t + 60.1),
          "the limit lasts until the window ends");
    check(!auth_limited(NULL, p1, t) && auth_failed(NULL, p1, t) == 0, "a NULL limiter limits nothing");
    /* a flood of addresses: the table keeps working, never grows */
    for (unsigned i = 0; i < 20000; i++) {
        struct sockaddr_in x = {0};
        x.sin_family = AF_INET;
        x.sin_addr.s_addr = htonl(0x0a000000u + i);
        auth_failed(l, (const struct sockaddr *)&x, t + 10);
    }
    check(auth_failed(l, p2, t + 11) == 0, "after 20000 other addresses, a new one starts from zero");
    auth_limiter_free(l);
    return test_report("test_auth");
}
