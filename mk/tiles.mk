# mk/tiles.mk -- tools/tiles/: phongd-tiles, the tile client. It renders one
# large image as regions through a load balancer and stitches them. A client
# of the service, not part of it: it includes only the public headers (it
# validates the scene with scene.h as the daemon would) and it alone links
# libcurl. `phongd tiles ...` runs it.

TILES_OBJS := $(B)/tools/tiles/tiles.o
TILES_LIBS := -lcurl -lpng16 -lz

PROGRAMS += $(B)/phongd-tiles
$(B)/phongd-tiles: $(B)/tools/tiles/main.o $(TILES_OBJS) $(SCENE_OBJS) $(UTIL_OBJS) | $(DEPS_STAMP)
	$(CC) $(FINAL_LDFLAGS) -o $@ $^ $(TILES_LIBS) $(SCENE_LIBS) $(CORE_LIBS)

# The unit test includes tools/tiles/tiles.c (to reach its statics) and links
# the scene layer it validates with.
$(B)/tests/unit/test_tiles: $(SCENE_OBJS) $(UTIL_OBJS)
$(B)/tests/unit/test_tiles: TEST_LIBS = -lmpfr -lgmp $(TILES_LIBS) $(SCENE_LIBS) $(CORE_LIBS)
