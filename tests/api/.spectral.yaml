# The Spectral ruleset tests/api/lint.sh runs on api/openapi.yaml: the stock
# `spectral:oas` rules (its recommended set, each at its own severity), and
# the one exception below. lint.sh fails on any error or warning.
extends: ["spectral:oas"]
overrides:
  # NotFound and MethodNotAllowed describe the answers to requests that match
  # no operation: a path phongd does not have (404) and a method a path does
  # not serve (405, with Allow). OpenAPI has no place for those but
  # components; tests/api/live.sh checks the daemon's 404 and 405 against
  # them. Only these two are exempt: any other unused component still warns.
  - files:
      - "../../api/openapi.yaml#/components/responses/NotFound"
      - "../../api/openapi.yaml#/components/responses/MethodNotAllowed"
    rules:
      oas3-unused-component: "off"
