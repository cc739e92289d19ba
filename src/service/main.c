/* main.c -- phongd's entry point: configuration, the daemon or a one-shot
 * command, signals. */
#include <errno.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "service/config.h"
#include "service/handler.h"
#include "service/http.h"
#include "service/notify.h"
#include "service/oneshot.h"
#include "util/alloc.h"

extern char **environ;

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
    mem_keep_freed();
    if (cfg.release_idle) mem_one_heap();
    /* SIGTERM and SIGINT are taken by sigwait() below, in this thread only:
     * block them before MHD starts its threads, which inherit the mask */
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    sigaddset(&sigs, SIGHUP);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);

    errno = 0;
    struct http_server *s = http_start(&cfg, err, sizeof err);
    if (!s) {
        fprintf(stderr, "phongd: %s\n", err);
        return errno == EINVAL ? 2 : 1;
    }
    bool v6 = strchr(cfg.bind, ':') != NULL;
    printf("phongd %s listening on %s://%s%s%s:%u\n", PHONGD_VERSION,
           cfg.tls_cert ? "https" : "http", v6 ? "[" : "", cfg.bind, v6 ? "]" : "", http_port(s));
    fflush(stdout);
    /* under systemd (Type=notify): the socket is bound and served from now on */
    if (notify_send("READY=1") < 0)
        fprintf(stderr, "phongd: NOTIFY_SOCKET: %s (the service manager is not told)\n",
                strerror(errno));

    int sig = 0;
    for (;;) {
        if (sigwait(&sigs, &sig) != 0) continue;
        if (sig != SIGHUP) break;
        /* SIGHUP: the tokens again; never a token in the log */
        notify_send("RELOADING=1");
        int n = http_reload(s, err, sizeof err);
        notify_send("READY=1");
        if (n < 0) fprintf(stderr, "phongd: SIGHUP: %s (the old tokens stay)\n", err);
        else if (cfg.auth_token_file && !cfg.quiet)
            fprintf(stderr, "phongd: SIGHUP: %d token%s from %s\n", n, n == 1 ? "" : "s",
                    cfg.auth_token_file);
    }
    notify_send("STOPPING=1");
    if (!cfg.quiet) fprintf(stderr, "phongd: signal %d: draining\n", sig);
    int cut = http_drain(s, cfg.drain_timeout);
    if (cut > 0)
        fprintf(stderr, "phongd: drain: %d request%s still in flight after %u s (--drain-timeout), "
                "cut\n", cut, cut == 1 ? "" : "s", cfg.drain_timeout);
    http_stop(s);
    if (!cfg.quiet) fprintf(stderr, "phongd: stopped\n");
    return 0;
}

/* `phongd tiles ...` runs the tile client, a program of its own so that only
 * it links libcurl: phongd-tiles beside this executable, else on PATH. */
static int run_tiles(char **argv)
{
    char self[4096];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 32);
    if (n > 0) {
        self[n] = '\0';
        char *slash = strrchr(self, '/');
        if (slash) {
            strcpy(slash + 1, "phongd-tiles");
            execv(self, argv);
        }
    }
    execvp("phongd-tiles", argv);
    fprintf(stderr, "phongd tiles: cannot run phongd-tiles: %s\n", strerror(errno));
    return 2;
}

int main(int argc, char **argv)
{
    mem_init_from_env();
    signal(SIGPIPE, SIG_IGN);
    if (argc >= 2 && !strcmp(argv[1], "render")) return oneshot_main("phongd", argc - 1, argv + 1, true);
    if (argc >= 2 && !strcmp(argv[1], "intensities"))
        return oneshot_main("phongd", argc - 1, argv + 1, false);
    if (argc >= 2 && !strcmp(argv[1], "tiles")) return run_tiles(argv + 1);
    return serve(argc, argv);
}
