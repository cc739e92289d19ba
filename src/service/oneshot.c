/* oneshot.c -- `phong render|intensities` and `phongd render|intensities`:
 * one request from a file, answered on stdout, with no socket (oneshot.h). */
#include "service/oneshot.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "service/config.h"
#include "service/handler.h"
#include "service/watchdog.h"
#include "util/alloc.h"
#include "util/body.h"

extern char **environ;

/* What read_all answers. */
enum read_result {
    READ_OK,
    READ_FAILED,    /* cannot read: errno says why */
    READ_TOO_LARGE, /* over the limit */
    READ_NO_MEMORY
};

/* Reads a whole file ("-" = stdin), at most limit bytes, into *data (*len
 * bytes, NUL-terminated; the caller frees it with mem_free). */
static enum read_result read_all(const char *path, size_t limit, char **data, size_t *len)
{
    FILE *f = strcmp(path, "-") ? fopen(path, "rb") : stdin;
    if (!f) return READ_FAILED;
    struct body b;
    body_init(&b, limit);
    enum read_result rc = READ_OK;
    char chunk[65536];
    size_t n;
    while ((n = fread(chunk, 1, sizeof chunk, f)) > 0) {
        enum body_result r = body_append(&b, chunk, n);
        if (r != BODY_OK) {
            rc = r == BODY_TOO_LARGE ? READ_TOO_LARGE : READ_NO_MEMORY;
            break;
        }
    }
    if (rc == READ_OK && ferror(f)) rc = READ_FAILED;
    int saved = errno;
    if (f != stdin) fclose(f);
    if (rc != READ_OK) {
        body_free(&b);
        errno = saved;
        return rc;
    }
    *data = body_take(&b, len);
    if (!*data) {
        *data = mem_alloc(1);
        if (!*data) return READ_NO_MEMORY;
        (*data)[0] = '\0';
    }
    return READ_OK;
}

/* The problem as ONE line of JSON on stderr (the same body HTTP would send). */
static void print_problem_json(const char *body, size_t len)
{
    fwrite(body, 1, len, stderr);
    fputc('\n', stderr);
}

static int print_problem(int status, const char *detail)
{
    struct handler_response rs;
    memset(&rs, 0, sizeof rs);
    handler_error(&rs, status, detail);
    print_problem_json(rs.body, rs.body_len);
    handler_response_free(&rs);
    return 1;
}

/* phongd render SCENE.json [-o OUT.png] / phongd intensities SCENE.json:
 * the same handler as POST /v1/render and /v1/intensities. Exit 0, 1 (the
 * request failed: the problem JSON on stderr) or 2 (usage). */
int oneshot_main(const char *prog, int argc, char **argv, bool render)
{
    struct config cfg;
    char err[256];
    if (config_parse(argc, argv, environ, &cfg, err, sizeof err) != 0) {
        fprintf(stderr, "%s %s: %s\n", prog, argv[0], err);
        return 2;
    }
    if (cfg.help) {
        fputs(config_usage(), stdout);
        return 0;
    }
    if (cfg.nargs != 1 || (!render && cfg.output)) {
        fprintf(stderr, "usage: %s render SCENE.json [-o OUT.png]\n"
                        "       %s intensities SCENE.json\n"
                        "('-' reads the scene from stdin; the output goes to stdout without -o)\n",
                prog, prog);
        return 2;
    }
    char *scene = NULL;
    size_t len = 0;
    enum read_result r = read_all(cfg.args[0], cfg.limits.max_body, &scene, &len);
    if (r == READ_FAILED) {
        fprintf(stderr, "%s %s: cannot read %s: %s\n", prog, argv[0], cfg.args[0], strerror(errno));
        return 2;
    }
    if (r == READ_TOO_LARGE) {
        char detail[128];
        snprintf(detail, sizeof detail, "the body is larger than the limit of %zu bytes",
                 cfg.limits.max_body);
        return print_problem(413, detail);
    }
    if (r == READ_NO_MEMORY) return print_problem(500, "out of memory while reading the body");

    struct handler_env env = handler_env_default();
    env.limits = cfg.limits;
    env.threads = cfg.threads;
    /* No pool is lent (env.pool stays NULL): the pipeline starts one for
     * this request only when the work is large enough for the threads to
     * pay for their start (a process that renders once pays it every time). */
    struct handler_request rq = {"POST", render ? "/v1/render" : "/v1/intensities",
                                 "application/json", scene, len, NULL, NULL};
    struct handler_response rs;
    /* no deadline unless one is asked for (--deadline, PHONGD_DEADLINE):
     * then the watchdog abandons the work as the daemon does */
    struct watchdog *wd = NULL;
    struct watchdog_entry wde;
    if (cfg.deadline_set && cfg.deadline > 0) {
        wd = watchdog_start(err, sizeof err);
        if (!wd) {
            mem_free(scene);
            fprintf(stderr, "%s %s: %s\n", prog, argv[0], err);
            return 2;
        }
        watchdog_add(wd, &wde, -1, watchdog_now() + cfg.deadline);
        env.cancel = &wde.flag;
        env.deadline = cfg.deadline;
    }
    handler_handle(&env, &rq, &rs);
    if (wd) {
        watchdog_remove(wd, &wde);
        watchdog_stop(wd);
    }
    mem_free(scene);
    int rc = 0;
    if (rs.status != 200) {
        print_problem_json(rs.body, rs.body_len);
        rc = 1;
    } else {
        const char *out = cfg.output ? cfg.output : "-";
        FILE *f = strcmp(out, "-") ? fopen(out, "wb") : stdout;
        if (!f || fwrite(rs.body, 1, rs.body_len, f) != rs.body_len ||
            (f == stdout ? fflush(f) : fclose(f)) != 0) {
            fprintf(stderr, "%s %s: cannot write %s: %s\n", prog, argv[0], out, strerror(errno));
            rc = 1;
        }
    }
    handler_response_free(&rs);
    return rc;
}
