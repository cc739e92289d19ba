/* phong_dispatch.h -- private to src/core/ and its tests: the dispatcher's
 * switches (phong.c) that change how an image is rendered but never its
 * bytes. They exist so that the tests can prove that (against the same
 * render without them); phong_render_rows passes none. Not part of the API. */
#ifndef PHONGD_PHONG_DISPATCH_H
#define PHONGD_PHONG_DISPATCH_H

#include "phong.h"

struct phong__render_opts {
    bool no_cull;       /* trace every pixel: no per-row span culling */
    bool scalar_double; /* the DOUBLE path on its scalar loop, never the batched kernel */
    /* with a flag, a row's span is rendered in chunks of about chunk_work
     * samples x (1 + lights) (0: PHONG__CANCEL_CHUNK_WORK; a test sets 1 for
     * 8-column chunks) */
    unsigned chunk_work;
};
#define PHONG__CANCEL_CHUNK_WORK 65536u

/* phong_render_rows with opts (NULL: none set). */
enum phong_result phong__render_rows_with(const struct phong_scene *s, const struct phong_rows *rows,
                                          void *out, struct phong_render_info *info,
                                          const struct phong__render_opts *opts);

#endif
