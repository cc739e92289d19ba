# mk/core.mk -- the shading core (src/phong*.c) and its tests.

# The float path's loops vectorise only at -O3, and only when sqrtf need not
# set errno and a masked-off lane may trap. Neither flag changes a result
# (IEEE semantics are kept; never -ffast-math: the exact rounding rules and
# the bit-identical stitching of regions depend on them). -std=c11 keeps
# -ffp-contract=off, so no fma is contracted and lanes match the scalar tail.
$(B)/src/phong_float.o: CFLAGS += -O3 -fno-math-errno -fno-trapping-math

$(B)/tests/unit/test_phong: $(B)/src/phong.o $(B)/src/phong_float.o $(B)/src/phong_points.o $(B)/src/alloc.o \
    $(B)/tests/ref/ref_mpfr.o
