# mk/deploy.mk -- running many replicas: the tile client (mk/tiles.mk) and
# the daemon behind a real nginx (tests/scale/).
#
#   make test-scale            two replicas behind nginx, 200 mixed requests,
#                              a replica killed mid-run, 64 tiles stitched
#   make B=build/x test-scale  in another build directory

# pngsame: compares two PNGs pixel for pixel (header, colour-space chunks,
# every sample); the scale test's judge of "stitched == full render".
TEST_EXTRA += $(B)/tests/scale/pngsame
$(B)/tests/scale/pngsame: tests/scale/pngsame.c | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FINAL_CFLAGS) $(FINAL_LDFLAGS) -o $@ $< -lpng16 -lz

# (pngdiff, the daemon's PNG comparer from mk/daemon.mk, is a second judge when built)
.PHONY: test-scale
test-scale: $(B)/phongd $(B)/phongd-tiles $(B)/tests/scale/pngsame $(filter $(B)/tools/pngdiff,$(TEST_EXTRA))
	@B=$(B) PHONGD=$(B)/phongd T=scale.sh tests/run.sh

# make stress: the drain scenario repeated (tests/scale/stress-run), not part
# of make test: ROUNDS drain rounds (default 2000, tens of minutes on two
# cores), each a SIGTERM of a replica behind nginx and of the daemon alone
# with renders in flight, every 200 compared with a daemon never signalled.
ROUNDS ?= 2000
.PHONY: stress
stress: $(B)/phongd
	@B=$(B) PHONGD=$(B)/phongd ROUNDS=$(ROUNDS) sh tests/scale/stress-run
