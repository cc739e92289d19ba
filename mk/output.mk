# mk/output.mk -- src/output/: the encoders of an answer: PNG (pngout.c,
# deflated with ISA-L's igzip, Debian libisal-dev) and the intensities JSON
# (intensities.c). They take the core's pixels and numbers; they know nothing
# of scenes or HTTP.

OUTPUT_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/output/*.c))
OUTPUT_LIBS := -lpng16 -lz -lisal

# the row filters and the byte swap vectorise only at -O3
$(B)/src/output/pngout.o: CFLAGS += -O3

$(B)/tests/unit/test_pngout: $(B)/src/output/pngout.o $(UTIL_OBJS)
$(B)/tests/unit/test_intensities: $(B)/src/output/intensities.o $(UTIL_OBJS)
# test_pngdet supplies the allocator itself (it places the ISA-L stream), so
# it links the body buffer and the pool but not src/util/alloc.o
$(B)/tests/unit/test_pngdet: $(B)/src/output/pngout.o $(B)/src/util/body.o $(B)/src/util/pool.o
$(B)/tests/unit/test_pngdet: TEST_LIBS = $(OUTPUT_LIBS) -lpthread
