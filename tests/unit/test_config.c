/* test_config.c -- defaults, environment, command line, and their order. */
#include <stdint.h>
#include <string.h>

#include "../testhelp.h"
#include "service/config.h"

static int parse(const char **argv, const char **env, struct config *c, char *err)
{
    int argc = 0;
    while (argv[argc]) argc++;
    return config_parse(argc, (char **)(uintptr_t)argv, (char **)(uintptr_t)env, c, err, 256);
}

int main(void)
{
    struct config c;
    char err[256];
    const char *a0[] = {"phongd", NULL};
    check(parse(a0, NULL, &c, err) == 0, "no arguments parse");
    check(!strcmp(c.bind, "127.0.0.1") && c.port == 8080, "defaults: 127.0.0.1:8080");
    check(c.threads >= 1, "default threads: the number of cores (at least 1)");
    check(c.limits.max_body == 8u << 20 && c.limits.max_pixels == 4096u * 4096u &&
              c.limits.max_points == 1000000 && c.limits.max_lights == 64,
          "default limits are the contract's: 8 MiB, 4096x4096, 1000000 points, 64 lights");
    check(!c.quiet && !c.help && !c.version && c.nargs == 0 && !c.output, "no flags set by default");

    const char *a1[] = {"phongd", "--port", "0", "--threads=3", "--max-body", "1M", "--max-pixels",
                  "100x200", "--max-points=10", "--max-lights", "2", "--max-inflight", "5",
                  "--timeout", "7", "--max-connections", "9", "--quiet", "--bind", "::1", NULL};
    check(parse(a1, NULL, &c, err) == 0, "every option parses");
    check(c.port == 0 && c.threads == 3 && c.limits.max_body == 1u << 20 &&
              c.limits.max_pixels == 20000 && c.limits.max_points == 10 &&
              c.limits.max_lights == 2 && c.max_inflight == 5 && c.timeout == 7 &&
              c.max_connections == 9 && c.quiet && !strcmp(c.bind, "::1"),
          "--name value and --name=value, K/M suffixes and WxH all land in the config");

    const char *env[] = {"HOME=/root", "PHONGD_PORT=1234", "PHONGD_MAX_BODY=2k", "PHONGD_QUIET=1",
                   "PHONGD_FAIL_ALLOC=3", "PHONGD_MAX_PIXELS=64x64", NULL};
    check(parse(a0, env, &c, err) == 0, "the environment parses (unknown PHONGD_ names ignored)");
    check(c.port == 1234 && c.limits.max_body == 2048 && c.quiet && c.limits.max_pixels == 4096,
          "PHONGD_PORT, PHONGD_MAX_BODY, PHONGD_QUIET, PHONGD_MAX_PIXELS are read");
    const char *a2[] = {"phongd", "--port", "99", NULL};
    check(parse(a2, env, &c, err) == 0 && c.port == 99, "the command line wins over the environment");
    const char *env0[] = {"PHONGD_QUIET=0", NULL};
    check(parse(a0, env0, &c, err) == 0 && !c.quiet, "PHONGD_QUIET=0 is off");

    /* contract 1.1: the response cache, the URL limit, CORS */
    check(parse(a0, NULL, &c, err) == 0 && c.cache_bytes == (size_t)64 << 20 &&
              c.max_url == 16384 && c.cors_origins[0] == '\0',
          "defaults: a 64 MiB cache, URLs up to 16 KiB, CORS off");
    const char *c3[] = {"phongd", "--cache-bytes", "0", "--max-url=1K", "--cors-origin",
                        "https://a.example", "--cors-origin", "http://b.example:8080,*", NULL};
    check(parse(c3, NULL, &c, err) == 0 && c.cache_bytes == 0 && c.max_url == 1024 &&
              !strcmp(c.cors_origins, "https://a.example,http://b.example:8080,*"),
          "--cache-bytes 0, --max-url 1K, --cors-origin repeated and as a list");
    const char *envc[] = {"PHONGD_CACHE_BYTES=1M", "PHONGD_CORS_ORIGIN=https://env.example", NULL};
    check(parse(a0, envc, &c, err) == 0 && c.cache_bytes == 1u << 20 &&
              !strcmp(c.cors_origins, "https://env.example"),
          "PHONGD_CACHE_BYTES and PHONGD_CORS_ORIGIN are read");
    const char *c4[] = {"phongd", "--cors-origin", "https://cli.example", NULL};
    check(parse(c4, envc, &c, err) == 0 && !strcmp(c.cors_origins, "https://cli.example"),
          "a --cors-origin on the command line replaces the environment's list");
    const char *badc[][4] = {{"phongd", "--cors-origin", "example.com", NULL},
                             {"phongd", "--cors-origin", "https://example.com/", NULL},
                             {"phongd", "--cors-origin", "https://", NULL},
                             {"phongd", "--cors-origin", "https://a,,https://b", NULL},
                             {"phongd", "--max-url", "100", NULL},
                             {"phongd", "--cache-bytes", "-1", NULL}};
    for (size_t i = 0; i < sizeof badc / sizeof badc[0]; i++)
        checkf(parse(badc[i], NULL, &c, err) == -1 && strstr(err, badc[i][1] + 2),
               "%s %s is refused, naming the option", badc[i][1], badc[i][2]);
    /* issue 12: the work limit, the deadline, tokens, TLS */
    check(parse(a0, NULL, &c, err) == 0 && c.limits.max_work == (uint64_t)1 << 31 && c.deadline == 30 &&
              !c.auth_token_file && !c.metrics_public && !c.tls_cert && !c.tls_key,
          "defaults: work 2^31, deadline 30 s, no tokens, /metrics closed, no TLS");
    const char *a12[] = {"phongd", "--max-work", "3G", "--deadline=0", "--auth-token-file", "/t",
                        "--metrics-public", "--tls-cert", "/c.pem", "--tls-key=/k.pem", NULL};
    check(parse(a12, NULL, &c, err) == 0 && c.limits.max_work == 3ull << 30 && c.deadline == 0 &&
              !strcmp(c.auth_token_file, "/t") && c.metrics_public && !strcmp(c.tls_cert, "/c.pem") &&
              !strcmp(c.tls_key, "/k.pem"),
          "--max-work 3G, --deadline=0, --auth-token-file, --metrics-public, --tls-cert, --tls-key=");
    const char *env12[] = {"PHONGD_MAX_WORK=1000", "PHONGD_DEADLINE=5", "PHONGD_AUTH_TOKEN_FILE=/e",
                           NULL};
    check(parse(a0, env12, &c, err) == 0 && c.limits.max_work == 1000 && c.deadline == 5 &&
              !strcmp(c.auth_token_file, "/e"),
          "PHONGD_MAX_WORK, PHONGD_DEADLINE, PHONGD_AUTH_TOKEN_FILE are read");
    check(parse(a0, NULL, &c, err) == 0 && !c.deadline_set && parse(a12, NULL, &c, err) == 0 &&
              c.deadline_set && parse(a0, env12, &c, err) == 0 && c.deadline_set,
          "deadline_set says whether --deadline or PHONGD_DEADLINE was given");
    const char *bad12a[] = {"phongd", "--max-work", "0", NULL};
    check(parse(bad12a, NULL, &c, err) == -1 && strstr(err, "max-work"), "--max-work 0 is refused");
    const char *bad12b[] = {"phongd", "--tls-cert", "", NULL};
    check(parse(bad12b, NULL, &c, err) == -1 && strstr(err, "tls-cert"), "an empty --tls-cert is refused");

    const char *bad1[] = {"phongd", "--port", "70000", NULL};
    check(parse(bad1, NULL, &c, err) == -1 && strstr(err, "port"), "--port 70000 is refused, naming --port");
    const char *bad2[] = {"phongd", "--frobnicate", NULL};
    check(parse(bad2, NULL, &c, err) == -1 && strstr(err, "--frobnicate"), "an unknown option is refused");
    const char *bad3[] = {"phongd", "--threads", NULL};
    check(parse(bad3, NULL, &c, err) == -1, "a missing value is refused");
    const char *bad4[] = {"phongd", "--max-body", "12Q", NULL};
    check(parse(bad4, NULL, &c, err) == -1, "a bad suffix is refused");
    const char *bad5[] = {"phongd", "--threads", "0", NULL};
    check(parse(bad5, NULL, &c, err) == -1, "--threads 0 is refused");
    const char *bad6[] = {"phongd", "--max-pixels", "x5", NULL};
    check(parse(bad6, NULL, &c, err) == -1, "--max-pixels x5 is refused");
    const char *envbad[] = {"PHONGD_PORT=abc", NULL};
    check(parse(a0, envbad, &c, err) == -1 && strstr(err, "PHONGD_PORT"),
          "a bad environment value is refused, naming the variable");
    const char *envhelp[] = {"PHONGD_HELP=1", NULL};
    check(parse(a0, envhelp, &c, err) == 0 && !c.help, "PHONGD_HELP is not an option");

    const char *a3[] = {"render", "scene.json", "-o", "out.png", "--threads", "2", NULL};
    check(parse(a3, NULL, &c, err) == 0 && c.nargs == 1 && !strcmp(c.args[0], "scene.json") &&
              c.output && !strcmp(c.output, "out.png") && c.threads == 2,
          "one-shot arguments: positional scene, -o file, options mixed in");
    const char *a4[] = {"render", "-", "-o", "-", NULL};
    check(parse(a4, NULL, &c, err) == 0 && c.nargs == 1 && !strcmp(c.args[0], "-") &&
              !strcmp(c.output, "-"),
          "'-' is a positional argument (stdin / stdout)");
    const char *a5[] = {"phongd", "--help", "--version", NULL};
    check(parse(a5, NULL, &c, err) == 0 && c.help && c.version, "--help and --version are flags");
    check(strstr(config_usage(), "--max-connections") != NULL, "the usage text lists the options");

    /* issue 22's options */
    check(parse(a0, NULL, &c, err) == 0 && c.header_timeout == 10 && c.min_rate == 1024 &&
              c.min_rate_window == 10 && c.max_body_memory == 0 && c.auth_fail_limit == 10 &&
              c.max_answer_memory == (size_t)256 << 20 && !c.tls_priorities && !c.log_json,
          "defaults: --header-timeout 10, --min-rate 1K over 10 s, --auth-fail-limit 10, text log");
    const char *n1[] = {"phongd", "--header-timeout", "0", "--min-rate", "2K", "--min-rate-window=3",
                        "--max-body-memory", "64M", "--max-answer-memory", "0", "--auth-fail-limit", "0",
                        "--tls-priorities", "NORMAL", "--log-format", "json", NULL};
    check(parse(n1, NULL, &c, err) == 0 && c.header_timeout == 0 && c.min_rate == 2048 &&
              c.min_rate_window == 3 && c.max_body_memory == (size_t)64 << 20 &&
              c.max_answer_memory == 0 && c.auth_fail_limit == 0 && c.tls_priorities &&
              !strcmp(c.tls_priorities, "NORMAL") && c.log_json,
          "every new option parses");
    const char *envn[] = {"PHONGD_LOG_FORMAT=json", "PHONGD_MIN_RATE=5", NULL};
    check(parse(a0, envn, &c, err) == 0 && c.log_json && c.min_rate == 5,
          "PHONGD_LOG_FORMAT and PHONGD_MIN_RATE from the environment");
    const char *nb1[] = {"phongd", "--log-format", "xml", NULL};
    check(parse(nb1, NULL, &c, err) == -1 && strstr(err, "text or json"), "--log-format xml: refused");
    const char *nb2[] = {"phongd", "--min-rate-window", "0", NULL};
    check(parse(nb2, NULL, &c, err) == -1 && strstr(err, "min-rate-window"), "--min-rate-window 0: refused");
    const char *nb3[] = {"phongd", "--tls-priorities", "", NULL};
    check(parse(nb3, NULL, &c, err) == -1, "an empty --tls-priorities: refused");
    const char *newopts[] = {"--header-timeout", "--min-rate ", "--min-rate-window", "--max-body-memory",
                             "--max-answer-memory", "--auth-fail-limit", "--tls-priorities",
                             "--log-format"};
    for (size_t i = 0; i < sizeof newopts / sizeof newopts[0]; i++)
        checkf(strstr(config_usage(), newopts[i]) != NULL, "--help lists %s", newopts[i]);
    return test_report("test_config");
}
