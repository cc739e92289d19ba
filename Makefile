# phongd -- a Phong-lighting network service.
#
#   make            build build/phongd, build/phong and build/phongd-tiles
#                   (installs missing Debian packages first)
#   make run        build, start the daemon on 127.0.0.1:8080, render the example
#   make test       build and run every test suite; ends with "N passed, N failed"
#   make test T=test_scene      run only the suites whose name contains T
#                               (with its folder: T=browser, T=integration)
#   make sanitize   the whole test suite under -fsanitize=address,undefined
#   make install    the programs, man pages, unit and configuration file to FHS
#                   places: PREFIX=/usr/local DESTDIR= BINDIR MANDIR SYSCONFDIR
#                   UNITDIR DOCDIR honoured (mk/package.mk)
#   make man        build/man/phongd.8, phong.1, phongd-tiles.1 (scdoc)
#   make deb        build/phongd_<version>-1_<arch>.deb with dpkg-buildpackage
#   make test-package  build the package, lintian, its contents, the unpacked
#                   daemon against the README, install/upgrade/purge (minutes)
#   make format     clang-format every C source in place
#   make clean
#
#   make check-layers  refuse an include that points up the layers (also in make test)
#
# The tree is layered, and the build follows it: one fragment per layer or
# program in mk/, read in the order below, each naming its objects and the
# libraries it needs, so that every program links only the layers it uses.
#
#   src/util/     allocation wrapper, bounded buffers, number tables   (libc)
#   src/core/     the pure shading core; its API is include/phong.h    (libm, pthread)
#   src/scene/    JSON -> validated scene; include/scene.h, problem.h   (cJSON)
#   src/output/   PNG and intensities encoders                         (libpng, ISA-L)
#   src/service/  handler, HTTP glue, metrics, config; phongd, phong   (libmicrohttpd)
#   tools/tiles/  phongd-tiles, the tile client; public headers only   (libcurl)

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
# CPPFLAGS and CFLAGS come last: dpkg-buildflags' hardening (_FORTIFY_SOURCE,
# -fstack-protector-strong) in the package build.
FINAL_CFLAGS = $(STD) $(WARN) $(OPTIMIZATION) $(DEBUG) $(SAN) -Iinclude -Isrc -MMD -MP $(CPPFLAGS) $(CFLAGS)
FINAL_LDFLAGS = $(SAN) $(LDFLAGS)
# The layers' objects and libraries are named by their fragments (mk/*.mk):
# UTIL_OBJS, CORE_OBJS, SCENE_OBJS, OUTPUT_OBJS, SERVICE_OBJS, ... and
# CORE_LIBS, SCENE_LIBS, OUTPUT_LIBS, ... Every object, for `make format`'s
# list and the dependency files:
SRCS         = $(wildcard src/*/*.c tools/*/*.c)
# The deps.txt stages a goal installs: `make` and `make run` the build stage
# only, `make install` and `make deb` the package stage too (scdoc, debhelper,
# lintian), every other goal (make test, sanitize, test-package ...) the test
# stage as well. The Dockerfile's build stage sets DEPS_STAGES=build, and
# debian/rules DEPS_STAGES= (nothing: dpkg-buildpackage checks Build-Depends).
GOALS        := $(or $(MAKECMDGOALS),all)
BUILD_GOALS  := all run deps clean format check-layers
PKG_GOALS    := install man deb test-package
DEPS_STAGES  ?= build$(if $(filter $(PKG_GOALS),$(GOALS)), package)$(if \
                $(filter-out $(BUILD_GOALS) install man deb,$(GOALS)), test)
# One stamp per build directory and set of stages, so that `make test` after
# `make run` installs the test stage.
empty       :=
space       := $(empty) $(empty)
DEPS_STAMP  := build/.deps-$(subst /,_,$(B))-$(subst $(space),-,$(strip $(DEPS_STAGES)))

# Test programs, one per tests/unit/test_*.c; mk/*.mk add their prerequisites.
TEST_SRCS   := $(wildcard tests/unit/test_*.c)
TEST_BINS   := $(TEST_SRCS:%.c=$(B)/%)
# Extra things `make test` must build first (fuzzers, tools); mk/*.mk append.
TEST_EXTRA  :=
# The programs `make` builds; mk/*.mk append.
PROGRAMS    :=
# What a unit test links besides its objects: the reference's MPFR and the
# libraries of every layer below the service (a test that needs more, such as
# the tile client's libcurl, adds it for itself).
TEST_LIBS    = -lmpfr -lgmp $(PNG_READ_LIBS) $(OUTPUT_LIBS) $(SCENE_LIBS) $(CORE_LIBS)

.DEFAULT_GOAL := all
# The fragments come before the rules so that what they add to PROGRAMS,
# TEST_EXTRA ... is seen by the prerequisites below. The order is the layers'.
include mk/util.mk mk/core.mk mk/scene.mk mk/output.mk mk/service.mk mk/tiles.mk \
        mk/deploy.mk mk/api.mk mk/reliability.mk mk/bench.mk mk/layers.mk mk/package.mk

.PHONY: all deps run test sanitize clean format
all: $(PROGRAMS)

deps: $(DEPS_STAMP)
$(DEPS_STAMP): deps.txt tools/deps.sh
	@mkdir -p $(dir $@)
	tools/deps.sh $(DEPS_STAGES)
	@touch $@

$(B)/%.o: %.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) -c -o $@ $<

# A unit test links the layers its fragment names as prerequisites, and
# their libraries (TEST_LIBS, set per test by the fragments).
$(B)/tests/unit/test_%: $(B)/tests/unit/test_%.o
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(TEST_LIBS)

# Objects made by the pattern chains are kept, so a second `make test` relinks nothing.
.SECONDARY:

run: $(B)/phongd | $(DEPS_STAMP)
	@tools/run-example.sh $(B)/phongd

test: $(PROGRAMS) $(TEST_BINS) $(TEST_EXTRA) | $(DEPS_STAMP)
	@B=$(B) PHONGD=$(B)/phongd PHONG=$(B)/phong T="$(T)" tests/run.sh

sanitize:
	$(MAKE) test B=build/san OPTIMIZATION=-O1 \
	    SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"

format:
	clang-format -i $(SRCS) $(wildcard src/*/*.h tools/*/*.h) include/*.h tests/*.h tests/unit/*.c

clean:
	rm -rf build

# (not build/deb: the package's build copy has a tree of its own)
-include $(shell find build -path build/deb -prune -o -name '*.d' -print 2>/dev/null)
