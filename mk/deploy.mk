# mk/deploy.mk -- running many replicas: the tile client (src/tiles.c, the
# `phongd tiles` command) and its test behind a real nginx (tests/scale/).
#
#   make test-scale            two replicas behind nginx, 200 mixed requests,
#                              a replica killed mid-run, 64 tiles stitched
#   make B=build/x test-scale  in another build directory

# The tile client speaks HTTP with libcurl's multi interface. Unit and
# integration tests link every object but main.o, tiles.o included.
LIBS      += -lcurl
TEST_LIBS += -lcurl

# pngsame: compares two PNGs pixel for pixel (header, colour-space chunks,
# every sample); the scale test's judge of "stitched == full render".
TEST_EXTRA += $(B)/tests/scale/pngsame
$(B)/tests/scale/pngsame: tests/scale/pngsame.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $< -lpng16 -lz

# (pngdiff, the daemon's PNG comparer from mk/daemon.mk, is a second judge when built)
.PHONY: test-scale
test-scale: $(B)/phongd $(B)/tests/scale/pngsame $(filter $(B)/tools/pngdiff,$(TEST_EXTRA))
	@B=$(B) PHONGD=$(B)/phongd T=scale.sh tests/run.sh

# The tile client's unit test includes src/tiles.c (to reach its statics) and
# links scene.c and what it needs (listed here: mk/scene.mk's SCENE_OBJS is
# not defined yet when this fragment is read).
$(B)/tests/unit/test_tiles: $(B)/src/scene.o $(B)/src/json_check.o $(B)/src/problem.o \
    $(B)/src/alloc.o
