# mk/reliability.mk -- hostile input, load and faults (issue 7).
#
#   make test                the short forms: tests/reliability/*.sh (slow
#                            clients, abusive bodies, faults, allocation
#                            failure), tests/load/load.sh (16 connections, 5 s),
#                            and the fuzzers below via tests/fuzz/fuzz.sh
#   make loadtest            the full load run: 64 connections, 30 s
#   make reliability-full    the slow-client suite with 500 connections for 20 s
#   make memcheck            every tests/integration/*.sh with phongd under
#                            valgrind memcheck (tests/reliability/phongd-valgrind)
#   make reliability-report  runs the reliability and load suites,
#                            daemon_deadline.sh, test_phong's cancellation and
#                            each fuzzer for FUZZ_SECONDS, then writes
#                            tests/RELIABILITY.md from the recorded figures
#                            (rows of earlier `make loadtest` / `make memcheck`
#                            runs in the same B are kept if recorded on the
#                            same code; report.py refuses older ones, marks
#                            stale kept sections, and fails when it did either)
#   make reliability-all     loadtest, reliability-full, memcheck, stress,
#                            worstcase, cancel-report, then reliability-report:
#                            the whole file

# --- fuzzers: the request handler and the intensities printer -----------------
FUZZERS += fuzz_handler fuzz_intensities

# Everything below the socket, compiled by clang for libFuzzer (scene.mk's
# rule): service.mk's HANDLER_OBJS, so a new file is picked up without editing
# this list. The embedded files ($(B)/gen/openapi.c, ui.c) are compiled by
# clang again, never mixing in gcc objects.
HANDLER_GEN_OBJS = $(filter $(B)/gen/%,$(HANDLER_OBJS))
HANDLER_FUZZ_OBJS = $(patsubst $(B)/%,$(B)/fuzzobj/%,$(filter-out $(HANDLER_GEN_OBJS),$(HANDLER_OBJS))) \
                    $(addprefix $(B)/fuzzobj/,$(HANDLER_GEN_OBJS))

$(B)/fuzz/fuzz_handler: $(B)/fuzzobj/tests/fuzz/fuzz_handler.o $(HANDLER_FUZZ_OBJS)
$(B)/fuzz/fuzz_handler: FUZZ_LIBS = $(HANDLER_LIBS) $(PNG_READ_LIBS) $(EXR_READ_LIBS)
$(B)/fuzz/fuzz_intensities: $(B)/fuzzobj/tests/fuzz/fuzz_intensities.o \
    $(addprefix $(B)/fuzzobj/src/,output/intensities.o util/body.o util/alloc.o util/pool.o)

TEST_EXTRA += $(B)/fuzz/fuzz_handler $(B)/fuzz/fuzz_intensities

# --- the in-process allocation-failure sweep -----------------------------------
TEST_EXTRA += $(B)/tests/reliability/failalloc
$(B)/tests/reliability/failalloc: $(B)/tests/reliability/failalloc.o $(HANDLER_OBJS)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(HANDLER_LIBS)

# --- per-output cancellation figures (test_pipeline) ----------------------------
# make cancel-report: the CPU time every output spends after its flag is set,
# into tests/RELIABILITY.md's kept section "cancel-outputs"
.PHONY: cancel-report
cancel-report: $(B)/tests/unit/test_pipeline
	@mkdir -p $(B)/reliability
	CANCEL_FIGURES=$(B)/reliability/cancel-outputs.txt $(B)/tests/unit/test_pipeline
	python3 tests/reliability/section.py tests/RELIABILITY.md cancel-outputs \
	    "Cancellation per output: CPU spent after the flag" <$(B)/reliability/cancel-outputs.txt

# --- the long runs and the report ---------------------------------------------
.PHONY: loadtest reliability-full memcheck reliability-report
loadtest: $(B)/phongd $(filter %/pngdiff,$(TEST_EXTRA))
	@B=$(B) PHONGD=$(B)/phongd LOAD_CONNS=64 LOAD_SECONDS=30 LOAD_NAME=loadtest \
	    sh tests/load/load.sh

reliability-full: $(B)/phongd $(filter %/pngdiff,$(TEST_EXTRA))
	@B=$(B) PHONGD=$(B)/phongd REL_FULL=1 SLOW_CONNS=500 SLOW_NAME=slowloris-full \
	    sh tests/reliability/slowloris.sh

memcheck: $(B)/phongd $(TEST_BINS) $(TEST_EXTRA)
	@B=$(B) PHONGD_REAL=$(B)/phongd tests/reliability/memcheck-run

# (every fuzzer in FUZZERS is built in the recipe: fragments read after this
# one, scene.mk among them, still add to FUZZERS)
reliability-report: $(B)/phongd $(TEST_EXTRA) $(B)/tests/unit/test_phong
	@$(MAKE) --no-print-directory B=$(B) $(addprefix $(B)/fuzz/,$(FUZZERS)) >/dev/null
	@B=$(B) PHONGD=$(B)/phongd FUZZERS="$(FUZZERS)" FUZZ_SECONDS=$(FUZZ_SECONDS) \
	    tests/reliability/report-run; st=$$?; \
	python3 tests/reliability/report.py $(B) tests/RELIABILITY.md || st=1; exit $$st

# make reliability-all: every run tests/RELIABILITY.md shows, then the report;
# the whole file on the tree's code (an hour or more: make stress is 2000
# rounds, make memcheck every integration suite under valgrind)
.PHONY: reliability-all
reliability-all: $(B)/phongd $(TEST_BINS) $(TEST_EXTRA)
	@st=0; \
	for t in loadtest reliability-full memcheck stress worstcase cancel-report; do \
	    echo "=== make $$t"; $(MAKE) --no-print-directory B=$(B) $$t || st=1; \
	done; \
	$(MAKE) --no-print-directory B=$(B) reliability-report || st=1; exit $$st

# make worstcase: the most expensive requests the default limits accept,
# timed on one core on both paths (tests/reliability/worstcase-run; minutes)
.PHONY: worstcase
worstcase: $(B)/phongd $(B)/tools/worstcase
	@B=$(B) PHONGD=$(B)/phongd sh tests/reliability/worstcase-run
