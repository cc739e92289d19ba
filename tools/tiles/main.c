/* main.c -- phongd-tiles: the tile client as a program of its own (tiles.h).
 * Only this program links libcurl; `phongd tiles ...` runs it. */
#include "tiles.h"

int main(int argc, char **argv) { return tiles_main(argc, argv); }
