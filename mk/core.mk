# mk/core.mk -- src/core/: the pure shading core behind include/phong.h, and
# its tests. libm, pthread and MPFR (the correctly rounded points' last
# resort, phong_exact.c; it allocates its numbers, nothing else in the core
# does): no I/O, no other layer.

CORE_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/core/*.c))
CORE_LIBS := -lmpfr -lgmp -lm -lpthread

# The kernels' loops (phong_float.c, phong_dbatch.c) vectorise only at -O3,
# and only when sqrt need not set errno and a masked-off lane may trap.
# Neither flag changes a result (IEEE semantics are kept; never -ffast-math:
# the exact rounding rules and the bit-identical stitching of regions depend
# on them). -std=c11 keeps -ffp-contract=off, so no fma is contracted and
# lanes match the scalar tail. core_hooks.o is those two sources again, for
# test_phong, and must be compiled as they are.
CORE_KERNEL_CFLAGS := -O3 -fno-math-errno -fno-trapping-math
$(B)/src/core/phong_float.o $(B)/src/core/phong_dbatch.o: CFLAGS += $(CORE_KERNEL_CFLAGS)
$(B)/tests/unit/core_hooks.o: CFLAGS += $(CORE_KERNEL_CFLAGS)
# The points path (x87 long double and its pairs), the scalar DOUBLE arithmetic and its
# loop, the output transfer and the dispatcher gain from -O3's inlining;
# -O3 alone changes no result (no reassociation, no contraction under
# -std=c11). The figures are bench/RESULTS.md's.
$(B)/src/core/phong_points.o: CFLAGS += -O3
# phong_exact.c: sqrtl inline (no errno to set); neither flag changes a result
$(B)/src/core/phong_exact.o: CFLAGS += -O3 -fno-math-errno -fno-trapping-math
$(B)/src/core/phong.o $(B)/src/core/phong_shade.o $(B)/src/core/phong_colour.o \
    $(B)/src/core/phong_scalar.o: CFLAGS += -O3

# test_phong reaches the kernels' statics through core_hooks.o (phong_test.h),
# which holds the two kernels: it replaces their objects. It renders
# image.term as a render gets it (scene_term_material: scene.mk adds the
# scene layer's objects).
CORE_KERNEL_OBJS := $(B)/src/core/phong_float.o $(B)/src/core/phong_dbatch.o
$(B)/tests/unit/test_phong: $(filter-out $(CORE_KERNEL_OBJS),$(CORE_OBJS)) $(B)/tests/unit/core_hooks.o \
    $(B)/tests/ref/ref_mpfr.o $(B)/tests/ref/ref_cr.o $(UTIL_OBJS)
$(B)/tests/unit/test_phong: TEST_LIBS = -lmpfi -lmpfr -lgmp $(SCENE_LIBS) $(CORE_LIBS)
# test_phong counts the rows the batched kernel renders (its own wrapper of
# phong__render_row_dbatch, which phong.c calls), to show the batch really ran.
$(B)/tests/unit/test_phong: LDFLAGS += -Wl,--wrap=phong__render_row_dbatch

# The core's own timing harness (not part of make test): make B=... $(B)/tests/perf/core_perf
$(B)/tests/perf/core_perf: $(B)/tests/perf/core_perf.o $(CORE_OBJS) $(UTIL_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(CORE_LIBS)

