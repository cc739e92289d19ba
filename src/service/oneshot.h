/* oneshot.h -- one request without a server: `phong render SCENE.json -o
 * OUT.png`, `phong intensities SCENE.json` (and the same as `phongd render`,
 * `phongd intensities`).
 *
 * The scene is read from a file ("-" for stdin), handled by exactly the code
 * that answers POST /v1/render and /v1/intensities (handler.h), and the body
 * written to -o FILE or stdout; an error is the problem JSON, one line on
 * stderr. The `phong` program links this and the layers below it, but not
 * the HTTP server, so it starts without libmicrohttpd and GnuTLS.
 */
#ifndef PHONGD_ONESHOT_H
#define PHONGD_ONESHOT_H

#include <stdbool.h>

/* prog names the program in messages ("phong", "phongd"); argv[0] is the command ("render" or "intensities"); argv[1..] its options
 * and the scene path, as config_parse() reads them. render selects
 * /v1/render, else /v1/intensities. Returns the exit status: 0 written, 1 the
 * request failed (problem on stderr) or the output could not be written, 2 a
 * usage error or an unreadable scene. */
int oneshot_main(const char *prog, int argc, char **argv, bool render);

#endif
