# mk/core.mk -- the shading core (src/phong*.c) and its tests.

# The float path's loops vectorise only at -O3, and only when sqrtf need not
# set errno and a masked-off lane may trap. Neither flag changes a result
# (IEEE semantics are kept; never -ffast-math: the exact rounding rules and
# the bit-identical stitching of regions depend on them). -std=c11 keeps
# -ffp-contract=off, so no fma is contracted and lanes match the scalar tail.
$(B)/src/phong_float.o: CFLAGS += -O3 -fno-math-errno -fno-trapping-math
# The points path (x87 long double) is ~20 % faster at -O3 (more inlining,
# fewer 80-bit spills), the scalar double path ~15 %; -O3 alone changes no
# result (no reassociation, no contraction under -std=c11).
$(B)/src/phong_points.o: CFLAGS += -O3
$(B)/src/phong.o: CFLAGS += -O3
# The DOUBLE path's batched kernel: the float path's flags, for the same reasons.
$(B)/src/phong_dbatch.o: CFLAGS += -O3 -fno-math-errno -fno-trapping-math
$(B)/tests/unit/test_phong $(B)/tests/perf/core_perf: $(B)/src/phong_dbatch.o

# test_phong counts the rows the batched kernel renders (its own wrapper of
# phong__render_row_dbatch), to show the batch really ran.
$(B)/tests/unit/test_phong: LDFLAGS += -Wl,--wrap=phong__render_row_dbatch
$(B)/tests/unit/test_phong: $(B)/src/phong.o $(B)/src/phong_float.o $(B)/src/phong_points.o $(B)/src/alloc.o \
    $(B)/tests/ref/ref_mpfr.o

# The core's own timing harness (not part of make test): make B=... $(B)/tests/perf/core_perf
$(B)/tests/perf/core_perf: $(B)/tests/perf/core_perf.o $(B)/src/phong.o $(B)/src/phong_float.o \
    $(B)/src/phong_points.o $(B)/src/alloc.o
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ -lm -lpthread
