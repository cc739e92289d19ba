# mk/service.mk -- src/service/: the handler (parse -> core -> encode, every
# error a problem), the libmicrohttpd glue, metrics and configuration, and
# the two programs built on them:
#
#   $(B)/phongd   the daemon (and `phongd render|intensities|tiles`)
#   $(B)/phong    the one-shot renderer: the handler without the HTTP server,
#                 so it loads neither libmicrohttpd nor GnuTLS
#
# Also the OpenAPI document and the playground's files (ui/) embedded at build
# time, and the pngdiff test tool.

# The handler and what it reaches, without a socket: what `phong`, the unit
# tests, the allocation sweep and the handler fuzzer link.
HANDLER_OBJS = $(filter-out $(B)/src/service/http.o $(B)/src/service/main.o \
                   $(B)/src/service/notify.o $(B)/src/service/phong_main.o,$(SERVICE_OBJS)) \
               $(B)/gen/openapi.o $(B)/gen/ui.o \
               $(OUTPUT_OBJS) $(SCENE_OBJS) $(CORE_OBJS) $(UTIL_OBJS)
# xxHash for the ETags and the cache's table, Nettle for base64url (GET ?scene=)
HANDLER_LIBS = -lxxhash -lnettle -lpthread $(OUTPUT_LIBS) $(SCENE_LIBS) $(CORE_LIBS)
SERVICE_OBJS := $(patsubst %.c,$(B)/%.o,$(wildcard src/service/*.c))
SERVICE_LIBS := -lmicrohttpd -lgnutls

PROGRAMS += $(B)/phongd $(B)/phong
$(B)/phongd: $(B)/src/service/main.o $(B)/src/service/http.o $(B)/src/service/notify.o \
             $(HANDLER_OBJS) | $(DEPS_STAMP)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(SERVICE_LIBS) $(HANDLER_LIBS)
# phong starts once per image, so what the dynamic loader does counts: the
# libraries that have a static archive in Debian (libxxhash-dev, nettle-dev,
# zlib1g-dev, libmpfr-dev and libgmp-dev: MPFR is only for the exact
# intensities, and a render never calls it) are linked into it, fewer
# objects to map and relocate and fewer pages to fault in (OpenEXRCore,
# which needs the shared zlib, is loaded only for an EXR: src/output/exr.c;
# ISA-L and cJSON have no archive in Debian). The Debian package sets PHONG_STATIC= (debian/rules):
# Debian wants no embedded copy of a library (Policy 4.13), so that a
# security update of zlib reaches phong too.
PHONG_STATIC ?= -lxxhash -lnettle -lz -lmpfr -lgmp
comma := ,
PHONG_LIBS = $(if $(strip $(PHONG_STATIC)),-Wl$(comma)-Bstatic $(PHONG_STATIC) -Wl$(comma)-Bdynamic) \
             $(filter-out $(PHONG_STATIC),$(HANDLER_LIBS))
$(B)/phong: $(B)/src/service/phong_main.o $(HANDLER_OBJS) | $(DEPS_STAMP)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(PHONG_LIBS)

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

# The playground (issue 15): the files of ui/ as C arrays the same way, with
# their media types, served at GET / (ui/index.html) and GET /ui/NAME. A new
# file here also needs its route in src/service/handler.c.
UI_FILES := ui/index.html ui/app.js ui/style.css ui/icon.svg
$(B)/gen/ui.c: $(UI_FILES) mk/service.mk
	@mkdir -p $(dir $@)
	@{ echo '/* generated from ui/ by mk/service.mk: do not edit */'; \
	  echo '#include "service/handler.h"'; \
	  for f in $(UI_FILES); do \
	    n=$$(echo "$$f" | sed 's/[^A-Za-z0-9]/_/g'); \
	    echo "static const unsigned char $$n[] = {"; \
	    od -An -v -tx1 "$$f" | sed -e 's/\([0-9a-f][0-9a-f]\)/0x\1,/g' -e 's/ //g'; \
	    echo '0x00};'; \
	  done; \
	  echo 'const struct handler_ui_file handler_ui_files[] = {'; \
	  for f in $(UI_FILES); do \
	    n=$$(echo "$$f" | sed 's/[^A-Za-z0-9]/_/g'); \
	    case "$$f" in \
	      *.html) t='text/html; charset=utf-8' ;; \
	      *.js) t='text/javascript; charset=utf-8' ;; \
	      *.css) t='text/css; charset=utf-8' ;; \
	      *.svg) t='image/svg+xml' ;; \
	      *) echo "mk/service.mk: no media type for $$f" >&2; exit 1 ;; \
	    esac; \
	    echo "    {\"/$$f\", \"$$t\", $$n, sizeof $$n - 1},"; \
	  done; \
	  echo '};'; \
	  echo 'const size_t handler_ui_files_count = sizeof handler_ui_files / sizeof handler_ui_files[0];'; \
	} > $@.tmp && mv $@.tmp $@
$(B)/gen/ui.o: $(B)/gen/ui.c | $(DEPS_STAMP)
	$(CC) $(FINAL_CFLAGS) -c -o $@ $<

# pngdiff: decode PNGs with libpng, print their header and chunks, compare
# two pixel for pixel (the integration tests' judge).
TEST_EXTRA += $(B)/tools/pngdiff
$(B)/tools/pngdiff: tests/tools/pngdiff.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $< -lpng16 -lz

# corevalues: the core's own doubles for a /v1/intensities scene as hex floats,
# which daemon_endpoints.sh compares, bit for bit, with the numbers printed.
TEST_EXTRA += $(B)/tools/corevalues
$(B)/tools/corevalues: tests/tools/corevalues.c $(SCENE_OBJS) $(CORE_OBJS) $(UTIL_OBJS) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $(filter %.c %.o,$^) $(SCENE_LIBS) $(CORE_LIBS)

# pngmeasure: the encoder x level x filter table behind pngout.c's choice (not
# part of `make test`; run by hand: make B=... $(B)/tools/pngmeasure).
$(B)/tools/pngmeasure: tests/tools/pngmeasure.c $(HANDLER_OBJS) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $(filter %.c %.o,$^) $(HANDLER_LIBS)

$(B)/tests/unit/test_config: $(B)/src/service/config.o $(UTIL_OBJS)
# the handler reaches every layer below it: link what `phong` links, but its main
$(B)/tests/unit/test_handler: $(HANDLER_OBJS)
$(B)/tests/unit/test_handler: TEST_LIBS = -lmpfr -lgmp $(PNG_READ_LIBS) $(HANDLER_LIBS)
# the response cache and the query reader, each alone
# (test_cache.c includes cache.c itself, with a colliding hash)
$(B)/tests/unit/test_cache: $(UTIL_OBJS)
$(B)/tests/unit/test_cache: TEST_LIBS = -lxxhash -lpthread
$(B)/tests/unit/test_query: $(B)/src/service/query.o $(B)/src/scene/problem.o $(UTIL_OBJS)
$(B)/tests/unit/test_query: TEST_LIBS = -lnettle $(SCENE_LIBS)
# the canonical form and the ETag: the scene layer and etag.c
$(B)/tests/unit/test_etag: $(B)/src/service/etag.o $(SCENE_OBJS) $(UTIL_OBJS)
$(B)/tests/unit/test_etag: TEST_LIBS = -lxxhash $(SCENE_LIBS) $(CORE_LIBS)
$(B)/tests/unit/test_auth: $(B)/src/service/auth.o $(UTIL_OBJS)

# worstcase: one core's time for a scene on each path (tests/reliability/worstcase.sh)
$(B)/tools/worstcase: tests/tools/worstcase.c $(SCENE_OBJS) $(CORE_OBJS) $(UTIL_OBJS) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $(filter %.c %.o,$^) $(SCENE_LIBS) $(CORE_LIBS)
