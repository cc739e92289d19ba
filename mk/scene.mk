# mk/scene.mk -- src/scene/: request bodies into validated scenes (scene.c,
# json_check.c, problem.c; the API is include/scene.h and problem.h), their
# unit tests, and the fuzzers' build rules.
#
#   make fuzz FUZZ_SECONDS=300   every fuzzer in FUZZERS, FUZZ_SECONDS each
#   make test                    includes tests/fuzz/fuzz.sh: every built
#                                fuzzer, FUZZ_SECONDS (default 15) each
#
# A fuzzer <name> is tests/fuzz/<name>.c, built into $(B)/fuzz/<name> by clang
# with -fsanitize=fuzzer,address,undefined; its seed corpus is
# tests/fuzz/corpus/<name>/ and its dictionary tests/fuzz/<name>.dict (both
# optional). Another fragment adds one with
#   FUZZERS += fuzz_x
#   $(B)/fuzz/fuzz_x: $(B)/fuzzobj/tests/fuzz/fuzz_x.o $(B)/fuzzobj/src/....o
# (the link rule below is generic). Objects for fuzzers live in
# $(B)/fuzzobj/, compiled by clang with -fsanitize=fuzzer-no-link, apart from
# $(B)/src/*/*.o (which `make sanitize` builds with gcc's ASan).

SCENE_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/scene/*.c))
SCENE_LIBS := -lcjson

$(B)/tests/unit/test_scene: $(SCENE_OBJS) $(UTIL_OBJS)
$(B)/tests/unit/test_fastparse: $(SCENE_OBJS) $(UTIL_OBJS)
$(B)/tests/unit/test_problem: $(B)/src/scene/problem.o $(UTIL_OBJS)
# the core's test renders image.term as a render gets it (scene_term_material)
$(B)/tests/unit/test_phong: $(SCENE_OBJS)
# the correctly rounded intensities (issue 24) against the MPFI reference,
# on random, hard and constructed scenes and on every scene of the tree
$(B)/tests/unit/test_exact: $(CORE_OBJS) $(SCENE_OBJS) $(UTIL_OBJS) $(B)/tests/ref/ref_cr.o
$(B)/tests/unit/test_exact: TEST_LIBS = -lmpfi $(SCENE_LIBS) $(CORE_LIBS)

FUZZ_SECONDS ?= 15
export FUZZ_SECONDS
FUZZ_CC      ?= clang
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=undefined \
                -fno-omit-frame-pointer
FUZZ_CFLAGS   = $(STD) $(WARN) -O1 -g $(FUZZ_SAN) -fsanitize=fuzzer-no-link -Iinclude -Isrc -MMD -MP
# a fuzzer links no server: the libraries of the layers below it
FUZZ_LIBS     = $(OUTPUT_LIBS) $(SCENE_LIBS) $(CORE_LIBS)
FUZZERS      += fuzz_scene

$(B)/fuzzobj/%.o: %.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -c -o $@ $<

$(B)/fuzz/%: $(B)/fuzzobj/tests/fuzz/%.o
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_SAN) -fsanitize=fuzzer -o $@ $^ $(FUZZ_LIBS)

# a layer's objects as the fuzzers build them
FUZZ_SCENE_OBJS = $(patsubst $(B)/%,$(B)/fuzzobj/%,$(SCENE_OBJS) $(UTIL_OBJS))
$(B)/fuzz/fuzz_scene: $(B)/fuzzobj/tests/fuzz/fuzz_scene.o $(FUZZ_SCENE_OBJS)

TEST_EXTRA += $(B)/fuzz/fuzz_scene

# The fast points reader against the general path (differential).
FUZZERS += fuzz_fastparse
$(B)/fuzz/fuzz_fastparse: $(B)/fuzzobj/tests/fuzz/fuzz_fastparse.o $(FUZZ_SCENE_OBJS)
TEST_EXTRA += $(B)/fuzz/fuzz_fastparse

# The prerequisites are named in the recipe, expanded when it runs, so that
# fragments read after this one can still add to FUZZERS.
.PHONY: fuzz
fuzz:
	$(MAKE) B=$(B) $(addprefix $(B)/fuzz/,$(FUZZERS))
	B=$(B) FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZERS="$(FUZZERS)" sh tests/fuzz/fuzz.sh

# The parser's own timing harness (not part of make test):
#   make B=... $(B)/tests/perf/scene_perf && $(B)/tests/perf/scene_perf BODY.json [runs]
$(B)/tests/perf/scene_perf: $(B)/tests/perf/scene_perf.o $(SCENE_OBJS) $(UTIL_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(SCENE_LIBS) $(CORE_LIBS)

# test_points_illcond: ill-conditioned intensities points (R.V near 0, huge
# and tiny values) against the MPFR reference, the scenes parsed as a
# request's are
$(B)/tests/unit/test_points_illcond: $(CORE_OBJS) $(SCENE_OBJS) $(B)/tests/ref/ref_mpfr.o $(UTIL_OBJS)
$(B)/tests/unit/test_points_illcond: TEST_LIBS = -lmpfr -lgmp $(SCENE_LIBS) $(CORE_LIBS)
