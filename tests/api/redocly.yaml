# The Redocly CLI configuration tests/api/lint.sh runs on api/openapi.yaml:
# the stock `recommended` rules, each at its own severity, and the one
# exception below. lint.sh fails on any error or warning.
extends:
  - recommended
rules:
  # NotFound and MethodNotAllowed describe the answers to requests that match
  # no operation: a path phongd does not have (404) and a method a path does
  # not serve (405, with Allow). OpenAPI has no place for those but
  # components; tests/api/live.sh checks the daemon's 404 and 405 against
  # them. Redocly can turn a rule off only for the whole document, so other
  # unused components are left to Spectral's oas3-unused-component, which
  # tests/api/.spectral.yaml turns off for these two alone.
  no-unused-components: off
