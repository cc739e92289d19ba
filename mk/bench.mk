# mk/bench.mk -- speed against error (issue 6).
#
#   make bench         the full run (< 10 min on 2 cores): core paths x scenes x
#                      256^2..2048^2, points, the intensities printer against
#                      snprintf + strtod, the daemon under wrk, POV-Ray, numpy
#                      and OSMesa peers; writes bench/RESULTS.md,
#                      bench/speed-vs-error.png and bench/PERFORMANCE.md, and
#                      puts the latter into README.md (bench/readme_perf.py)
#   make bench-exact   the correctly rounded intensities against the 1.1
#                      kernel, side by side: bench/EXACT.md (also in make bench)
#   make bench-quick   a subset (< 1 min) into $(B)/bench/quick/ (the committed
#                      report is only ever written by the full run)
#
# The MPFR reference is cached in $(B)/bench/ref/, keyed by the scene JSON, the
# sampled row step and a checksum of the reference's source (BENCH_REF_SALT), so
# a second run costs only the timings. Nothing here runs in `make test`.

BENCH_PY          ?= /usr/bin/python3
BENCH_DEPS_STAMP  := build/.deps-bench-$(subst /,_,$(B))
BENCH_TOOLS       := $(B)/bench/bench_core $(B)/bench/bench_print $(B)/bench/gl_sphere \
                     $(B)/bench/handler_bench
BENCH_SALT         = $$(cat tests/ref/ref_mpfr.c tests/ref/ref_mpfr.h include/phong.h | cksum | cut -d' ' -f1)

$(BENCH_DEPS_STAMP): deps.txt tools/deps.sh
	@mkdir -p $(dir $@)
	tools/deps.sh build test bench
	@touch $@

$(B)/bench/bench_core.o: CFLAGS += -Itests
$(B)/bench/bench_core.o $(B)/bench/textbook.o: | $(BENCH_DEPS_STAMP)

# Only the objects it needs: the core, the scene parser and what they call.
BENCH_CORE_OBJS := $(CORE_OBJS) $(SCENE_OBJS) $(OUTPUT_OBJS) $(UTIL_OBJS)
$(B)/bench/bench_core: $(B)/bench/bench_core.o $(B)/bench/textbook.o $(BENCH_CORE_OBJS) \
    $(B)/tests/ref/ref_mpfr.o
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(TEST_LIBS)

# The correctly rounded points path against the one it replaced (issue 24):
# 1.1's long double kernel (src/core/phong_points.c as it was before the
# merge, after issue 23 moved its threads out), kept in bench/baseline/ and
# built here with its entry point renamed, so that both run side by side in
# one process.
BENCH_TOOLS += $(B)/bench/bench_exact
$(B)/bench/base_points.o: bench/baseline/phong_points_1.1.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) -O3 -Dphong_shade_points=base_shade_points -c -o $@ $<
$(B)/bench/bench_exact: $(B)/bench/bench_exact.o $(B)/bench/base_points.o $(CORE_OBJS) $(SCENE_OBJS) \
    $(UTIL_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(SCENE_LIBS) $(CORE_LIBS)

# The same kernel under its own names, in a daemon of its own: the end-to-end
# baseline of bench/exact_e2e.py (POST /v1/intensities on both daemons).
BENCH_TOOLS += $(B)/bench/phongd-base
$(B)/bench/base_points_plain.o: bench/baseline/phong_points_1.1.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) -O3 -c -o $@ $<
# (every service object but phong's main: whatever phongd links)
$(B)/bench/phongd-base: $(filter-out $(B)/src/service/phong_main.o,$(SERVICE_OBJS)) \
    $(B)/gen/openapi.o $(B)/gen/ui.o $(OUTPUT_OBJS) $(SCENE_OBJS) \
    $(filter-out $(B)/src/core/phong_points.o $(B)/src/core/phong_exact.o,$(CORE_OBJS)) $(UTIL_OBJS) \
    $(B)/bench/base_points_plain.o
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(SERVICE_LIBS) $(HANDLER_LIBS)

# The intensities printer against snprintf + strtod (the ratio test_intensities
# no longer asserts: a timing is a figure for the report, not a test).
$(B)/bench/bench_print: $(B)/bench/bench_print.o $(B)/src/output/intensities.o $(UTIL_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ -lm -lpthread

# The handler in-process, for the HTTP-overhead ratio (what `phong` links).
$(B)/bench/handler_bench: $(B)/bench/handler_bench.o $(HANDLER_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(HANDLER_LIBS)

$(B)/bench/gl_sphere: bench/peers/gl_sphere.c | $(BENCH_DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $< -lOSMesa -lGLU -lpng16 -lz -lm

.PHONY: bench bench-quick bench-tools
bench-tools: $(PROGRAMS) $(BENCH_TOOLS)

bench: bench-tools
	BENCH_REF_SALT=$(BENCH_SALT) $(BENCH_PY) bench/run.py --mode full --build $(B) --report bench
	$(BENCH_PY) bench/readme_perf.py bench/PERFORMANCE.md README.md
	$(BENCH_PY) bench/exact_report.py $(B) bench/EXACT.md

# The correctly rounded intensities against the 1.1 kernel alone (issue 24):
# bench/EXACT.md, a few minutes
.PHONY: bench-exact
bench-exact: $(B)/bench/bench_exact $(B)/bench/phongd-base $(B)/phongd
	$(BENCH_PY) bench/exact_report.py $(B) bench/EXACT.md

bench-quick: bench-tools
	BENCH_REF_SALT=$(BENCH_SALT) $(BENCH_PY) bench/run.py --mode quick --build $(B) \
	    --report $(B)/bench/quick
