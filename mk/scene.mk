# mk/scene.mk -- scene documents (src/scene.c, src/json_check.c, src/problem.c),
# their unit tests and the fuzzers.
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
# $(B)/src/*.o (which `make sanitize` builds with gcc's ASan).

SCENE_OBJS := $(B)/src/scene.o $(B)/src/json_check.o $(B)/src/problem.o $(B)/src/alloc.o

$(B)/tests/unit/test_scene: $(SCENE_OBJS)
$(B)/tests/unit/test_fastparse: $(SCENE_OBJS)
$(B)/tests/unit/test_problem: $(B)/src/problem.o $(B)/src/alloc.o

FUZZ_SECONDS ?= 15
export FUZZ_SECONDS
FUZZ_CC      ?= clang
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=undefined \
                -fno-omit-frame-pointer
FUZZ_CFLAGS   = $(STD) $(WARN) -O1 -g $(FUZZ_SAN) -fsanitize=fuzzer-no-link -Iinclude -MMD -MP
FUZZERS      += fuzz_scene

$(B)/fuzzobj/%.o: %.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -c -o $@ $<

$(B)/fuzz/%: $(B)/fuzzobj/tests/fuzz/%.o
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_SAN) -fsanitize=fuzzer -o $@ $^ $(LIBS)

$(B)/fuzz/fuzz_scene: $(B)/fuzzobj/tests/fuzz/fuzz_scene.o $(B)/fuzzobj/src/scene.o \
    $(B)/fuzzobj/src/json_check.o $(B)/fuzzobj/src/problem.o $(B)/fuzzobj/src/alloc.o

TEST_EXTRA += $(B)/fuzz/fuzz_scene

# The fast points reader against the general path (differential).
FUZZERS += fuzz_fastparse
$(B)/fuzz/fuzz_fastparse: $(B)/fuzzobj/tests/fuzz/fuzz_fastparse.o $(B)/fuzzobj/src/scene.o \
    $(B)/fuzzobj/src/json_check.o $(B)/fuzzobj/src/problem.o $(B)/fuzzobj/src/alloc.o
TEST_EXTRA += $(B)/fuzz/fuzz_fastparse

# The prerequisites are named in the recipe, expanded when it runs, so that
# fragments read after this one can still add to FUZZERS.
.PHONY: fuzz
fuzz:
	$(MAKE) B=$(B) $(addprefix $(B)/fuzz/,$(FUZZERS))
	B=$(B) FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZERS="$(FUZZERS)" sh tests/fuzz/fuzz.sh

# The parser's own timing harness (not part of make test):
#   make B=... $(B)/tests/perf/scene_perf && $(B)/tests/perf/scene_perf BODY.json [runs]
$(B)/tests/perf/scene_perf: $(B)/tests/perf/scene_perf.o $(SCENE_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(LIBS)
