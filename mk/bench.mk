# mk/bench.mk -- speed against error (issue 6).
#
#   make bench         the full run (< 10 min on 2 cores): core paths x scenes x
#                      256^2..2048^2, points, the intensities printer against
#                      snprintf + strtod, the daemon under wrk, POV-Ray, numpy
#                      and OSMesa peers; writes bench/RESULTS.md,
#                      bench/speed-vs-error.png and bench/PERFORMANCE.md, and
#                      puts the latter into README.md (bench/readme_perf.py)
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

bench-quick: bench-tools
	BENCH_REF_SALT=$(BENCH_SALT) $(BENCH_PY) bench/run.py --mode quick --build $(B) \
	    --report $(B)/bench/quick
