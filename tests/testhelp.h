/* testhelp.h -- the smallest test harness that does the job (after Redis's).
 *
 *   #include "testhelp.h"
 *   int main(void) {
 *       check(1 + 1 == 2, "one plus one is two");
 *       checkf(x == y, "region %d matches the full image", k);
 *       return test_report("test_example");
 *   }
 *
 * Each check prints "ok - sentence" or "FAIL - sentence (file:line)". The report
 * prints "RESULT <passed> <failed>" (read by tests/run.sh) and returns the exit
 * status: 0 when nothing failed. Failing checks are always printed; passing
 * ones only when TEST_VERBOSE is set, to keep logs of thousands of checks short.
 */
#ifndef PHONGD_TESTHELP_H
#define PHONGD_TESTHELP_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

static unsigned long testhelp__passed, testhelp__failed;

static void testhelp__check(int ok, const char *file, int line, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void testhelp__check(int ok, const char *file, int line, const char *fmt, ...)
{
    static int verbose = -1;
    if (verbose < 0) verbose = getenv("TEST_VERBOSE") != NULL;
    if (ok) testhelp__passed++;
    else testhelp__failed++;
    if (ok && !verbose) return;
    va_list ap;
    va_start(ap, fmt);
    fputs(ok ? "ok - " : "FAIL - ", stdout);
    vprintf(fmt, ap);
    if (!ok) printf(" (%s:%d)", file, line);
    putchar('\n');
    va_end(ap);
    fflush(stdout);
}

#define check(cond, sentence) testhelp__check(!!(cond), __FILE__, __LINE__, "%s", sentence)
#define checkf(cond, ...) testhelp__check(!!(cond), __FILE__, __LINE__, __VA_ARGS__)

static inline int test_report(const char *suite)
{
    printf("%s: %lu passed, %lu failed\n", suite, testhelp__passed, testhelp__failed);
    printf("RESULT %lu %lu\n", testhelp__passed, testhelp__failed);
    fflush(stdout);
    return testhelp__failed ? 1 : 0;
}

#endif
