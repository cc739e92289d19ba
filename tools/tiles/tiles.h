/* tiles.h -- `phongd tiles`: render one large image as regions through a
 * load balancer and stitch them into one PNG.
 *
 *   phongd tiles SCENE.json --url http://HOST:PORT -o OUT.png
 *                [--tile N] [--parallel N] [--retries N] [--timeout SECONDS]
 *
 * A client only: it reads the scene (scene.h validates it exactly as the
 * daemon would), splits image.width x image.height into tiles of N x N
 * pixels (the last row and column smaller), POSTs each tile as the same scene
 * with "image.region" set to /v1/render over libcurl's multi interface, at
 * most --parallel at a time over keep-alive connections, retries a tile that
 * failed for a transport error, a 5xx or 429 or a damaged PNG up to --retries
 * times (exponential backoff from 100 ms, at most 2 s, or the server's
 * Retry-After up to 10 s; a 4xx is final), decodes every tile PNG with
 * libpng straight into its place and writes one PNG with the tiles' bit
 * depth, channels (alpha kept) and sRGB chunk. Since a region's pixels equal
 * the same pixels of the full render bit for bit, the stitched image equals
 * the full render pixel for pixel.
 *
 * The output is written to OUT.png.tmp.PID and renamed, so it either appears
 * whole or not at all. Exit status: 0 written; 1 a tile failed for good (the
 * server's answer is printed on stderr) or the output could not be written;
 * 2 usage error, unreadable or invalid scene (the problem JSON on stderr).
 */
#ifndef PHONGD_TILES_H
#define PHONGD_TILES_H

/* argv[0] is "tiles" (main.c passes the arguments after "phongd"). */
int tiles_main(int argc, char **argv);

#endif
