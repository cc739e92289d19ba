# mk/api.mk -- the API document's checks on their own (they also run in `make test`).
#
#   make lint-api   api/openapi.yaml against the vendored OpenAPI 3.1 meta-schema
#                   (python3-jsonschema), its $refs, and examples/*.json against
#                   the scene schema: tests/api/openapi.sh; then under Spectral
#                   (spectral:oas) and Redocly CLI (recommended), pinned in
#                   tests/api/package.json and installed there by `npm ci` on
#                   first use: tests/api/lint.sh

.PHONY: lint-api
lint-api: $(DEPS_STAMP)
	@B=$(B) PHONGD=$(B)/phongd T=openapi.sh tests/run.sh
	@B=$(B) PHONGD=$(B)/phongd T=lint.sh tests/run.sh
