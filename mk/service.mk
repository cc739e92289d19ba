# mk/service.mk -- src/service/: the handler (parse -> core -> encode, every
# error a problem), the libmicrohttpd glue, metrics and configuration, and
# the two programs built on them:
#
#   $(B)/phongd   the daemon (and `phongd render|intensities|tiles`)
#   $(B)/phong    the one-shot renderer: the handler without the HTTP server,
#                 so it loads neither libmicrohttpd nor GnuTLS
#
# Also the OpenAPI document embedded at build time and the pngdiff test tool.

# The handler and what it reaches, without a socket: what `phong`, the unit
# tests, the allocation sweep and the handler fuzzer link.
HANDLER_OBJS = $(filter-out $(B)/src/service/http.o $(B)/src/service/main.o \
                   $(B)/src/service/phong_main.o,$(SERVICE_OBJS)) \
               $(B)/gen/openapi.o $(OUTPUT_OBJS) $(SCENE_OBJS) $(CORE_OBJS) $(UTIL_OBJS)
HANDLER_LIBS = $(OUTPUT_LIBS) $(SCENE_LIBS) $(CORE_LIBS)
SERVICE_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/service/*.c))
SERVICE_LIBS := -lmicrohttpd -lgnutls

PROGRAMS += $(B)/phongd $(B)/phong
$(B)/phongd: $(B)/src/service/main.o $(B)/src/service/http.o $(HANDLER_OBJS) | $(DEPS_STAMP)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(SERVICE_LIBS) $(HANDLER_LIBS)
$(B)/phong: $(B)/src/service/phong_main.o $(HANDLER_OBJS) | $(DEPS_STAMP)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(HANDLER_LIBS)

# api/openapi.yaml as a C array. od and sed are in every Debian (coreutils,
# sed); no xxd, no objcopy tricks, so any C compiler builds it.
$(B)/gen/openapi.c: api/openapi.yaml mk/service.mk
	@mkdir -p $(dir $@)
	@{ echo '/* generated from api/openapi.yaml by mk/service.mk: do not edit */'; \
	  echo '#include "service/handler.h"'; \
	  echo 'const unsigned char phongd_openapi_yaml[] = {'; \
	  od -An -v -tx1 api/openapi.yaml | sed -e 's/\([0-9a-f][0-9a-f]\)/0x\1,/g' -e 's/ //g'; \
	  echo '0x00};'; \
	  echo 'const size_t phongd_openapi_yaml_len = sizeof phongd_openapi_yaml - 1;'; \
	} > $@.tmp && mv $@.tmp $@
$(B)/gen/openapi.o: $(B)/gen/openapi.c | $(DEPS_STAMP)
	$(CC) $(FINAL_CFLAGS) -c -o $@ $<

# pngdiff: decode PNGs with libpng, print their header and chunks, compare
# two pixel for pixel (the integration tests' judge).
TEST_EXTRA += $(B)/tools/pngdiff
$(B)/tools/pngdiff: tests/tools/pngdiff.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $< -lpng16 -lz

# pngmeasure: the encoder x level x filter table behind pngout.c's choice (not
# part of `make test`; run by hand: make B=... $(B)/tools/pngmeasure).
$(B)/tools/pngmeasure: tests/tools/pngmeasure.c $(B)/src/output/pngout.o $(UTIL_OBJS) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $(filter %.c %.o,$^) $(OUTPUT_LIBS)

$(B)/tests/unit/test_config: $(B)/src/service/config.o $(UTIL_OBJS)
# the handler reaches every layer below it: link what `phong` links, but its main
$(B)/tests/unit/test_handler: $(HANDLER_OBJS)
$(B)/tests/unit/test_auth: $(B)/src/service/auth.o $(UTIL_OBJS)

# worstcase: one core's time for a scene on each path (tests/reliability/worstcase.sh)
$(B)/tools/worstcase: tests/tools/worstcase.c $(SCENE_OBJS) $(CORE_OBJS) $(UTIL_OBJS) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $(filter %.c %.o,$^) $(SCENE_LIBS) $(CORE_LIBS)
