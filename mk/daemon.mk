# mk/daemon.mk -- the daemon around the core: HTTP glue, handler, PNG and
# intensities encoders, metrics, config; the OpenAPI document and the
# playground's files embedded at build time; the pngdiff test tool; the
# daemon's unit tests' objects.

# api/openapi.yaml as a C array. od and sed are in every Debian (coreutils,
# sed); no xxd, no objcopy tricks, so any C compiler builds it.
OBJS += $(B)/gen/openapi.o
$(B)/gen/openapi.c: api/openapi.yaml mk/daemon.mk
	@mkdir -p $(dir $@)
	@{ echo '/* generated from api/openapi.yaml by mk/daemon.mk: do not edit */'; \
	  echo '#include "handler.h"'; \
	  echo 'const unsigned char phongd_openapi_yaml[] = {'; \
	  od -An -v -tx1 api/openapi.yaml | sed -e 's/\([0-9a-f][0-9a-f]\)/0x\1,/g' -e 's/ //g'; \
	  echo '0x00};'; \
	  echo 'const size_t phongd_openapi_yaml_len = sizeof phongd_openapi_yaml - 1;'; \
	} > $@.tmp && mv $@.tmp $@
$(B)/gen/openapi.o: $(B)/gen/openapi.c | $(DEPS_STAMP)
	$(CC) $(FINAL_CFLAGS) -c -o $@ $<

# The playground (issue 15): the files of ui/ as C arrays the same way, with
# their media types, served at GET / (ui/index.html) and GET /ui/NAME. A new
# file here also needs its route in src/handler.c.
UI_FILES := ui/index.html ui/app.js ui/style.css ui/icon.svg
OBJS += $(B)/gen/ui.o
$(B)/gen/ui.c: $(UI_FILES) mk/daemon.mk
	@mkdir -p $(dir $@)
	@{ echo '/* generated from ui/ by mk/daemon.mk: do not edit */'; \
	  echo '#include "handler.h"'; \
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
	      *) echo "mk/daemon.mk: no media type for $$f" >&2; exit 1 ;; \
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

# pngmeasure: the encoder x level x filter table behind pngout.c's choice (not
# part of `make test`; run by hand: make B=... $(B)/tools/pngmeasure).
$(B)/tools/pngmeasure: tests/tools/pngmeasure.c $(filter-out $(B)/src/main.o,$(OBJS)) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $(filter %.c %.o,$^) $(LIBS)

DAEMON_UNIT_LIB = $(B)/src/alloc.o $(B)/src/body.o
$(B)/tests/unit/test_body: $(DAEMON_UNIT_LIB)
$(B)/tests/unit/test_pngout: $(B)/src/pngout.o $(DAEMON_UNIT_LIB)
$(B)/tests/unit/test_intensities: $(B)/src/intensities.o $(DAEMON_UNIT_LIB)
$(B)/tests/unit/test_config: $(B)/src/config.o $(DAEMON_UNIT_LIB)
# the handler reaches every module below it: link what the daemon links, but main
$(B)/tests/unit/test_handler: $(filter-out $(B)/src/main.o,$(OBJS))
