# mk/layers.mk -- the layering rule, checked (tools/check-layers; also run by
# `make test` through tests/build/check_layers.sh, which shows that it catches
# a violation planted on purpose).
#
#   make check-layers   fails on an include that points up the layers

.PHONY: check-layers
check-layers:
	@python3 tools/check-layers .
