/* test_auth.c -- src/service/auth.c: the token file and the Bearer check. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../testhelp.h"
#include "service/auth.h"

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
    write_file(path, "# comment\n\nalpha\n  beta-2  \r\ngamma");
    struct auth *a = auth_load(path, err, sizeof err);
    check(a != NULL, "a file of three tokens, a comment, a blank line and a CRLF loads");
    check(auth_check(a, "Bearer alpha") && auth_check(a, "Bearer beta-2") &&
              auth_check(a, "Bearer gamma"),
          "each token is accepted (spaces and CR around it dropped, no final newline needed)");
    check(auth_check(a, "bearer alpha") && auth_check(a, "BEARER  alpha "),
          "the scheme is case-insensitive; spaces around the token are allowed");
    check(!auth_check(a, NULL) && !auth_check(a, "") && !auth_check(a, "Bearer") &&
              !auth_check(a, "Bearer ") && !auth_check(a, "alpha") && !auth_check(a, "Basic alpha") &&
              !auth_check(a, "Beareralpha"),
          "no header, no token, no or another scheme: refused");
    check(!auth_check(a, "Bearer alph") && !auth_check(a, "Bearer alphaa") &&
              !auth_check(a, "Bearer Alpha") && !auth_check(a, "Bearer # comment") &&
              !auth_check(a, "Bearer beta"),
          "a prefix, an extension, another case, the comment: refused");
    char longt[AUTH_TOKEN_MAX + 20];
    memcpy(longt, "Bearer ", 7);
    memset(longt + 7, 'a', AUTH_TOKEN_MAX + 5);
    longt[7 + AUTH_TOKEN_MAX + 5] = '\0';
    check(!auth_check(a, longt), "a presented token longer than any accepted one: refused");

    /* reload */
    write_file(path, "delta\n");
    check(auth_reload(a, err, sizeof err) == 1 && auth_check(a, "Bearer delta") &&
              !auth_check(a, "Bearer alpha"),
          "reload: the new token in, the old ones out");
    write_file(path, "two words\n");
    check(auth_reload(a, err, sizeof err) == -1 && strstr(err, "line 1") && !strstr(err, "two words") &&
              auth_check(a, "Bearer delta"),
          "a bad file on reload: -1, the line named (not its content), the old tokens kept");
    write_file(path, "");
    check(auth_reload(a, err, sizeof err) == 0 && !auth_check(a, "Bearer delta"),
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
    return test_report("test_auth");
}
