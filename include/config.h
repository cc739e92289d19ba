/* config.h -- the daemon's settings: command line, then environment, then defaults.
 *
 * Every limit the service enforces lives in struct limits, so the scene
 * validator and the HTTP layer read the same numbers.
 */
#ifndef PHONGD_CONFIG_H
#define PHONGD_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define PHONGD_DEFAULT_MAX_BODY   (8u * 1024u * 1024u) /* bytes */
#define PHONGD_DEFAULT_MAX_PIXELS (4096u * 4096u)      /* width * height */
#define PHONGD_DEFAULT_MAX_POINTS 1000000u
#define PHONGD_DEFAULT_MAX_LIGHTS 64u

struct limits {
    size_t max_body;     /* request body bytes; more is 413 */
    uint64_t max_pixels; /* image.width * image.height; more is 422 */
    size_t max_points;   /* points on /v1/intensities; more is 422 */
    size_t max_lights;   /* lights; more is 422 */
};

/* The contract's default limits. */
static inline struct limits limits_default(void)
{
    struct limits l = {PHONGD_DEFAULT_MAX_BODY, PHONGD_DEFAULT_MAX_PIXELS,
                       PHONGD_DEFAULT_MAX_POINTS, PHONGD_DEFAULT_MAX_LIGHTS};
    return l;
}

#endif
