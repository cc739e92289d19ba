# phongd -- a Phong-lighting network service.
#
#   make            build build/phongd (installs missing Debian packages first)
#   make run        build, start the daemon on 127.0.0.1:8080, render the example
#   make test       build and run every test suite; ends with "N passed, N failed"
#   make test T=test_scene      run only the suites whose name contains T
#                               (with its folder: T=browser, T=integration)
#   make sanitize   the whole test suite under -fsanitize=address,undefined
#   make install    PREFIX=/usr/local DESTDIR= honoured
#   make format     clang-format every C source in place
#   make clean
#
# Feature areas add their own targets and test binaries in mk/*.mk.

PREFIX      ?= /usr/local
DESTDIR     ?=
BINDIR      ?= $(PREFIX)/bin
CC          ?= cc
# The build directory; `make sanitize` uses its own so the two never mix.
B           ?= build

OPTIMIZATION ?= -O2
DEBUG       ?= -g
STD         := -std=c11 -D_DEFAULT_SOURCE -D_POSIX_C_SOURCE=200809L
# -Wconversion is left off: the numeric core mixes int pixel indices with
# double arithmetic on purpose and the casts it would demand hide more than
# they show. -Wdouble-promotion stays on: it catches a float kernel that
# silently computes in double.
WARN        := -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes \
               -Wmissing-prototypes -Wundef -Wwrite-strings -Wdouble-promotion \
               -Wcast-qual -Wformat=2 -Wvla -Wnull-dereference
ifeq ($(WERROR),1)
WARN        += -Werror
endif
SAN         ?=
# Never -ffast-math: the contract's exact rounding rules depend on IEEE semantics.
FINAL_CFLAGS = $(STD) $(WARN) $(OPTIMIZATION) $(DEBUG) $(SAN) -Iinclude -MMD -MP $(CFLAGS)
FINAL_LDFLAGS = $(SAN) $(LDFLAGS)
LIBS        := -lmicrohttpd -lpng16 -lz -lcjson -lm -lpthread
TEST_LIBS   := -lmpfr -lgmp $(LIBS)

SRCS        := $(wildcard src/*.c)
OBJS        := $(SRCS:%.c=$(B)/%.o)
# Everything but the entry point: what the unit and integration tests link.
# (recursive: mk/*.mk may add generated objects to OBJS)
LIB_OBJS     = $(filter-out $(B)/src/main.o,$(OBJS))
DEPS_STAMP  := build/.deps-$(subst /,_,$(B))
# The deps.txt stages `make` installs; the Dockerfile's build stage sets `build` only.
DEPS_STAGES ?= build test

# Test programs, one per tests/unit/test_*.c; mk/*.mk add their prerequisites.
TEST_SRCS   := $(wildcard tests/unit/test_*.c)
TEST_BINS   := $(TEST_SRCS:%.c=$(B)/%)
# Extra things `make test` must build first (fuzzers, tools); mk/*.mk append.
TEST_EXTRA  :=

.DEFAULT_GOAL := all
# Feature fragments come before the rules so that what they add to OBJS,
# LIBS, TEST_EXTRA ... is seen by the prerequisites below.
-include mk/*.mk

.PHONY: all deps run test sanitize clean install format
all: $(B)/phongd

deps: $(DEPS_STAMP)
$(DEPS_STAMP): deps.txt tools/deps.sh
	@mkdir -p $(dir $@)
	tools/deps.sh $(DEPS_STAGES)
	@touch $@

$(B)/phongd: $(OBJS) | $(DEPS_STAMP)
	$(CC) $(FINAL_LDFLAGS) -o $@ $(OBJS) $(LIBS)

$(B)/%.o: %.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) -c -o $@ $<

$(B)/tests/unit/test_%: $(B)/tests/unit/test_%.o
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(TEST_LIBS)

# Objects made by the pattern chains are kept, so a second `make test` relinks nothing.
.SECONDARY:

run: $(B)/phongd
	@tools/run-example.sh $(B)/phongd

test: $(B)/phongd $(TEST_BINS) $(TEST_EXTRA)
	@B=$(B) PHONGD=$(B)/phongd T="$(T)" tests/run.sh

sanitize:
	$(MAKE) test B=build/san OPTIMIZATION=-O1 \
	    SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"

install: $(B)/phongd
	install -d $(DESTDIR)$(BINDIR)
	install -m 0755 $(B)/phongd $(DESTDIR)$(BINDIR)/phongd

format:
	clang-format -i src/*.c include/*.h tests/*.h tests/unit/*.c

clean:
	rm -rf build

-include $(shell find build -name '*.d' 2>/dev/null)
