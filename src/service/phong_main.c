/* phong_main.c -- `phong`, the one-shot renderer: the daemon's answer to one
 * request without the daemon (oneshot.h).
 *
 *   phong render SCENE.json [-o OUT.png]
 *   phong intensities SCENE.json
 *
 * It links the handler and the layers below it but not the HTTP server, so a
 * one-shot render loads neither libmicrohttpd nor GnuTLS (nor libcurl, which
 * only the tile client links). */
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "service/oneshot.h"
#include "util/alloc.h"

int main(int argc, char **argv)
{
    mem_init_from_env();
    mem_keep_freed();
    signal(SIGPIPE, SIG_IGN);
    if (argc >= 2 && !strcmp(argv[1], "render")) return oneshot_main("phong", argc - 1, argv + 1, true);
    if (argc >= 2 && !strcmp(argv[1], "intensities"))
        return oneshot_main("phong", argc - 1, argv + 1, false);
    fputs("usage: phong render SCENE.json [-o OUT.png]\n"
          "       phong intensities SCENE.json\n"
          "('-' reads the scene from stdin; the output goes to stdout without -o;\n"
          " the options are phongd's: phong render --help lists them)\n",
          stderr);
    return 2;
}
