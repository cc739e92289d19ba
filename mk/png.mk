# png.mk -- src/pngout.c deflates with ISA-L's igzip (Debian libisal-dev).
# TEST_LIBS is fixed with := before this file is read, so it gets -lisal too.
LIBS += -lisal
TEST_LIBS += -lisal
# the row filters and the byte swap vectorise only at -O3
$(B)/src/pngout.o: CFLAGS += -O3
