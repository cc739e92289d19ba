# mk/util.mk -- src/util/: what every layer above the core may use: the
# allocation wrapper (alloc.h, failure injection for the tests), the bounded
# byte buffer (body.h) and the exact decimal tables. libc only.

UTIL_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/util/*.c))

$(B)/tests/unit/test_body: $(UTIL_OBJS)
