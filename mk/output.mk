# mk/output.mk -- src/output/: the encoders of an answer: PNG (pngout.c,
# deflated with ISA-L's igzip, Debian libisal-dev), OpenEXR (exr.c, through
# OpenEXRCore, Debian libopenexr-dev) and the intensities JSON
# (intensities.c). They take the core's pixels and numbers; they know nothing
# of scenes or HTTP.

OUTPUT_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/output/*.c))
# OpenEXR's C library alone (OpenEXRCore, libopenexr-dev 3.1): not the C++
# libraries pkg-config's OpenEXR.pc lists
# OpenEXRCore is not linked: exr.c loads it on the first EXR, by the soname
# of the library the build finds (read when exr.o is compiled, after the
# packages are installed; the Debian 12 name if that fails).
# (pngout.c takes only libpng's filter constants from png.h: libpng itself is
# linked by what decodes PNGs, the tests and tools: PNG_READ_LIBS)
OUTPUT_LIBS   := -lz -lisal
PNG_READ_LIBS := -lpng16
EXR_SONAME   = $(or $(shell objdump -p "$$($(CC) -print-file-name=libOpenEXRCore-3_1.so)" 2>/dev/null | \
                 awk '/SONAME/ {print $$2}'),libOpenEXRCore-3_1.so.30)
EXR_CFLAGS   = -I/usr/include/OpenEXR -DEXR_SONAME='"$(EXR_SONAME)"'
$(B)/src/output/exr.o: CFLAGS += $(EXR_CFLAGS)

# the row filters and the byte swap vectorise only at -O3, and so does the
# EXR's half conversion
$(B)/src/output/pngout.o $(B)/src/output/exr.o: CFLAGS += -O3

$(B)/tests/unit/test_pngout: $(B)/src/output/pngout.o $(UTIL_OBJS)
$(B)/tests/unit/test_intensities: $(B)/src/output/intensities.o $(UTIL_OBJS)
$(B)/tests/unit/test_intensities: TEST_LIBS += -lpthread
# test_pngdet supplies the allocator itself (it places the ISA-L stream), so
# it links the body buffer and the pool but not src/util/alloc.o
$(B)/tests/unit/test_pngdet: $(B)/src/output/pngout.o $(B)/src/util/body.o $(B)/src/util/pool.o
$(B)/tests/unit/test_pngdet: TEST_LIBS = $(OUTPUT_LIBS) -lpthread
# the pipeline's row stage over a pool (src/output/pipeline.c, util/pool.c),
# and its blocks against its whole answers
$(B)/tests/unit/test_render_exec: $(OUTPUT_OBJS) $(CORE_OBJS) $(UTIL_OBJS)
$(B)/tests/unit/test_render_exec: TEST_LIBS = $(OUTPUT_LIBS) $(CORE_LIBS)
$(B)/tests/unit/test_pipeline: $(OUTPUT_OBJS) $(SCENE_OBJS) $(CORE_OBJS) $(UTIL_OBJS)
$(B)/tests/unit/test_pipeline: TEST_LIBS += $(EXR_READ_LIBS) $(OUTPUT_LIBS)
# What reads EXR files back (tests/tools/exrread.h) links OpenEXRCore itself.
EXR_READ_LIBS := -lOpenEXRCore-3_1
# the EXR test renders (core), encodes, and reads the file back with OpenEXRCore
$(B)/tests/unit/test_exr: $(OUTPUT_OBJS) $(CORE_OBJS) $(B)/tests/ref/ref_mpfr.o $(UTIL_OBJS)
$(B)/tests/unit/test_exr: TEST_LIBS += $(EXR_READ_LIBS) $(OUTPUT_LIBS)
$(B)/tests/unit/test_exr.o: CFLAGS += $(EXR_CFLAGS)
# the fuzzers' clang objects (scene.mk's rule) need the same include path
$(B)/fuzzobj/src/output/exr.o: FUZZ_CFLAGS += $(EXR_CFLAGS)

# exrsame: reads EXR files with OpenEXRCore and compares tiles with the full
# image (tests/integration/daemon_exr.sh's judge)
TEST_EXTRA += $(B)/tools/exrsame
$(B)/tools/exrsame: tests/tools/exrsame.c tests/tools/exrread.h | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(EXR_CFLAGS) $(FINAL_LDFLAGS) -o $@ $< $(EXR_READ_LIBS)
# the handler fuzzer decodes EXR answers with OpenEXRCore (tests/tools/exrread.h)
$(B)/fuzzobj/tests/fuzz/fuzz_handler.o: FUZZ_CFLAGS += $(EXR_CFLAGS)
