/* main.c -- phongd's entry point: configuration, the daemon or a one-shot
 * command, signals. */
#include <errno.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "alloc.h"
#include "body.h"
#include "config.h"
#include "handler.h"
#include "http.h"
#include "problem.h"
#include "tiles.h"

extern char **environ;

/* Reads a whole file ("-" = stdin), at most limit bytes. Returns 0, -1
 * (cannot read: errno), -2 (over the limit) or -3 (out of memory). */
static int read_all(const char *path, size_t limit, char **data, size_t *len)
{
    FILE *f = strcmp(path, "-") ? fopen(path, "rb") : stdin;
    if (!f) return -1;
    struct body b;
    body_init(&b, limit);
    int rc = 0;
    char chunk[65536];
    size_t n;
    while ((n = fread(chunk, 1, sizeof chunk, f)) > 0) {
        enum body_result r = body_append(&b, chunk, n);
        if (r != BODY_OK) {
            rc = r == BODY_TOO_LARGE ? -2 : -3;
            break;
        }
    }
    if (!rc && ferror(f)) rc = -1;
    int saved = errno;
    if (f != stdin) fclose(f);
    if (rc) {
        body_free(&b);
        errno = saved;
        return rc;
    }
    *data = body_take(&b, len);
    if (!*data) {
        *data = mem_alloc(1);
        if (!*data) return -3;
        (*data)[0] = '\0';
    }
    return 0;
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
static int one_shot(int argc, char **argv, bool render)
{
    struct config cfg;
    char err[256];
    if (config_parse(argc, argv, environ, &cfg, err, sizeof err) != 0) {
        fprintf(stderr, "phongd %s: %s\n", argv[0], err);
        return 2;
    }
    if (cfg.help) {
        fputs(config_usage(), stdout);
        return 0;
    }
    if (cfg.nargs != 1 || (!render && cfg.output)) {
        fprintf(stderr, "usage: phongd render SCENE.json [-o OUT.png]\n"
                        "       phongd intensities SCENE.json\n"
                        "('-' reads the scene from stdin; the output goes to stdout without -o)\n");
        return 2;
    }
    char *scene = NULL;
    size_t len = 0;
    int r = read_all(cfg.args[0], cfg.limits.max_body, &scene, &len);
    if (r == -1) {
        fprintf(stderr, "phongd %s: cannot read %s: %s\n", argv[0], cfg.args[0], strerror(errno));
        return 2;
    }
    if (r == -2) {
        char detail[128];
        snprintf(detail, sizeof detail, "the body is larger than the limit of %zu bytes",
                 cfg.limits.max_body);
        return print_problem(413, detail);
    }
    if (r == -3) return print_problem(500, "out of memory while reading the body");

    struct handler_env env = handler_env_default();
    env.limits = cfg.limits;
    env.threads = cfg.threads;
    struct handler_request rq = {"POST", render ? "/v1/render" : "/v1/intensities",
                                 "application/json", scene, len};
    struct handler_response rs;
    handler_handle(&env, &rq, &rs);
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
            fprintf(stderr, "phongd %s: cannot write %s: %s\n", argv[0], out, strerror(errno));
            rc = 1;
        }
    }
    handler_response_free(&rs);
    return rc;
}

static int serve(int argc, char **argv)
{
    struct config cfg;
    char err[256];
    if (config_parse(argc, argv, environ, &cfg, err, sizeof err) != 0) {
        fprintf(stderr, "phongd: %s\n", err);
        return 2;
    }
    if (cfg.help) {
        fputs(config_usage(), stdout);
        return 0;
    }
    if (cfg.version) {
        printf("phongd %s\n", PHONGD_VERSION);
        return 0;
    }
    if (cfg.nargs || cfg.output) {
        fprintf(stderr, "phongd: unexpected argument '%s' (try --help)\n",
                cfg.nargs ? cfg.args[0] : "-o");
        return 2;
    }
#ifdef __GLIBC__
    /* Keep freed request buffers in the heap instead of returning them to the
     * kernel: glibc's defaults mmap every block over 128 KiB (a 512x512 image,
     * its PNG, a large body) and unmap it on free, so every request paid its
     * page faults again -- measured as ~75 % of a 512x512 render's time. Up to
     * 32 MiB blocks now come from the heap, and the heap is trimmed only past
     * 64 MiB of free space at its top. */
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 64 << 20);
#endif
    /* SIGTERM and SIGINT are taken by sigwait() below, in this thread only:
     * block them before MHD starts its threads, which inherit the mask */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);

    struct http_server *s = http_start(&cfg, err, sizeof err);
    if (!s) {
        fprintf(stderr, "phongd: %s\n", err);
        return 1;
    }
    bool v6 = strchr(cfg.bind, ':') != NULL;
    printf("phongd %s listening on http://%s%s%s:%u\n", PHONGD_VERSION, v6 ? "[" : "", cfg.bind,
           v6 ? "]" : "", http_port(s));
    fflush(stdout);

    int sig = 0;
    while (sigwait(&sigs, &sig) != 0) {
    }
    if (!cfg.quiet) fprintf(stderr, "phongd: signal %d: draining\n", sig);
    http_drain(s, 30);
    http_stop(s);
    if (!cfg.quiet) fprintf(stderr, "phongd: stopped\n");
    return 0;
}

int main(int argc, char **argv)
{
    mem_init_from_env();
    signal(SIGPIPE, SIG_IGN);
    if (argc >= 2 && !strcmp(argv[1], "render")) return one_shot(argc - 1, argv + 1, true);
    if (argc >= 2 && !strcmp(argv[1], "intensities")) return one_shot(argc - 1, argv + 1, false);
    if (argc >= 2 && !strcmp(argv[1], "tiles")) return tiles_main(argc - 1, argv + 1);
    return serve(argc, argv);
}
