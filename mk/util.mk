# mk/util.mk -- src/util/: what every layer above the core may use: the
# allocation wrapper (alloc.h, failure injection for the tests), the bounded
# byte buffer (body.h), the exact decimal tables and the worker pool
# (pool.h). libc and pthread only.

UTIL_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/util/*.c))

$(B)/tests/unit/test_body: $(UTIL_OBJS)
$(B)/tests/unit/test_pool: $(UTIL_OBJS)
$(B)/tests/unit/test_pool: TEST_LIBS = -lpthread
