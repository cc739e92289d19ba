/* scene_test.h -- the scene layer's entry points for its tests, fuzzers and
 * timing harness (test_fastparse, fuzz_fastparse, scene_perf); the service
 * uses scene.h only. Defined in scene.c. */
#ifndef PHONGD_SCENE_TEST_H
#define PHONGD_SCENE_TEST_H

#include <stddef.h>

#include "problem.h"
#include "scene.h"

/* scene_parse without the fast "points" reader (the general path for every
 * byte). The outcome must be the same as scene_parse's. */
int scene_parse_general(const char *body, size_t len, enum scene_endpoint endpoint,
                        const struct limits *limits, struct scene *out, struct problem *err);

#endif
