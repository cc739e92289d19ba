# mk/core.mk -- src/core/: the pure shading core behind include/phong.h, and
# its tests. libm and pthread only: no I/O, no allocation, no other layer.

CORE_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/core/*.c))
CORE_LIBS := -lm -lpthread

# The float path's loops vectorise only at -O3, and only when sqrtf need not
# set errno and a masked-off lane may trap. Neither flag changes a result
# (IEEE semantics are kept; never -ffast-math: the exact rounding rules and
# the bit-identical stitching of regions depend on them). -std=c11 keeps
# -ffp-contract=off, so no fma is contracted and lanes match the scalar tail.
$(B)/src/core/phong_float.o: CFLAGS += -O3 -fno-math-errno -fno-trapping-math
# The points path (x87 long double) and the scalar double path gain from -O3's
# inlining; -O3 alone changes no result (no reassociation, no contraction
# under -std=c11). The figures are bench/RESULTS.md's.
$(B)/src/core/phong_points.o: CFLAGS += -O3
$(B)/src/core/phong.o: CFLAGS += -O3
# The DOUBLE path's batched kernel: the float path's flags, for the same reasons.
$(B)/src/core/phong_dbatch.o: CFLAGS += -O3 -fno-math-errno -fno-trapping-math

$(B)/tests/unit/test_phong: $(CORE_OBJS) $(B)/tests/ref/ref_mpfr.o $(UTIL_OBJS)
$(B)/tests/unit/test_phong: TEST_LIBS = -lmpfr -lgmp $(SCENE_LIBS) $(CORE_LIBS)

# The core's own timing harness (not part of make test): make B=... $(B)/tests/perf/core_perf
$(B)/tests/perf/core_perf: $(B)/tests/perf/core_perf.o $(CORE_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(CORE_LIBS)
