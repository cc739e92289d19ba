openapi: 3.1.0
jsonSchemaDialect: https://spec.openapis.org/oas/3.1/dialect/base
info:
  title: phongd
  version: 1.2.0
  summary: Phong lighting of one sphere, as a network service.
  description: |
    phongd shades one sphere with OpenGL's fixed-function Phong (or
    Blinn-Phong) lighting model: ambient, directional, point and spot lights,
    perspective or orthographic camera. It returns a PNG image
    (`POST /v1/render`) or the intensities at given surface points
    (`POST /v1/intensities`).

    The source of truth is the scene contract, version 1.1 (`scene-v1.1.md`);
    this document describes exactly that contract. Where the contract is
    silent, the choice made is written down in `api/CHOICES.md`.

    **Requests.** A body is `application/json`, parameters allowed
    (`application/json; charset=utf-8`); any other media type is 415. The
    body must be UTF-8 JSON without a byte-order mark and without duplicate
    keys (else 400), at most the server's body limit (8 MiB by default, else
    413), and a JSON object that satisfies the schemas below (else 422).

    **Rules no schema expresses** (all 422, with the pointer named):
    - `camera.look_at - camera.eye` non-zero (`/camera/look_at`), `camera.up`
      non-zero and not parallel to it (`/camera/up`); the eye and look-at
      checked are the effective ones, defaults included;
    - every light `direction` non-zero (`/lights/N/direction`), every
      `attenuation` not all zero (`/lights/N/attenuation`);
    - `image.region` inside the image: `x + w <= width`, `y + h <= height`
      (`/image/region`);
    - `image.bit_depth` 8 or 16 for `"format": "png"` (the default) and 16
      or 32 for `"format": "exr"` (`/image/bit_depth`); `image.encoding`
      `"linear"` with `"exr"` (`/image/encoding`); whichever of the two
      comes first in the document is reported (1.1);
    - `width * height` at most the server's pixel limit (16 777 216 by
      default; `/image`), at most the server's light limit of lights (64 by
      default; `/lights`), 1 to the server's point limit of points (1 000 000
      by default; `/points`), no point equal to `sphere.center`
      (`/points/N`);
    - the request's work at most the server's work limit (`--max-work`,
      2 147 483 648 = 2^31 by default): a render's work is
      `w * h * samples^2 * (1 + m)` for its region's `w x h` and the `m`
      lights that are not ambient (`/image`), an intensities request's is
      `points * (1 + m)` (`/points`); the detail states the request's work,
      the limit and what to lower. Checked once the scene is otherwise
      valid, before anything is rendered.

    **Errors** are `application/problem+json` (RFC 9457) with a JSON Pointer
    (RFC 6901) to the offending member. The first error in document order is
    reported. A member that is required but missing is reported at the
    pointer it would have (`/sphere`, `/points`, `/lights/0/type`). An
    unknown key is reported at the key itself. A path that does not exist is
    404; a known path with a method it does not serve is 405 with an `Allow`
    header (`GET, HEAD, POST, OPTIONS` for `/v1/render` and
    `/v1/intensities`, `GET, HEAD` for the others). When the server is
    saturated (too many requests in flight or too many connections) it
    answers 503 with `Retry-After`. A render or intensities request still
    being worked on at the server's deadline (`--deadline`, 30 s by
    default) is abandoned: 503 with `Retry-After` and a problem of type
    `urn:phongd:problem:deadline`; so is one whose client closed the
    connection, which gets no answer at all. A URL (path and query) longer than the
    server's limit (`--max-url`, 16 KiB by default) is 414, on any path.

    **Scenes by URL** (contract 1.1). `GET /v1/render?scene=…` and
    `GET /v1/intensities?scene=…` take the scene as the query parameter
    `scene`: the base64url (RFC 4648 §5) of the same JSON bytes a POST
    sends, `=` padding optional. The answer is the POST's, byte for byte, so
    `<img src="…/v1/render?scene=…">` works in any page and any HTTP cache
    can keep renders. `scene` missing, given twice, empty or not base64url,
    or another query parameter beside it, is 400
    (`urn:phongd:problem:invalid-query`, pointer `""`); the decoded bytes
    are then judged as a POST body (400 not JSON, 422 with the pointer).
    HEAD is answered like GET, without the body.

    **Caching** (contract 1.1). Every 200 of `/v1/render` and
    `/v1/intensities` carries a strong `ETag`: the XXH3-128 hash of the
    server's version and the *normalized* scene (every default filled in,
    numbers by value: `{"sphere": {}}` and the same scene spelled out in
    full share it, any change to a member changes it). A request whose
    `If-None-Match` holds that tag (weak comparison; a list, or `*`) gets
    304 with no body, and nothing is shaded; POST too, since a render is a
    safe computation. A GET's 200 and 304 carry
    `Cache-Control: public, max-age=86400`, or `private, max-age=86400` on a
    server with access tokens (`--auth-token-file`), whose every answer also
    says `Vary: Authorization`: a shared cache must not give one token
    holder's answer to another client. The server also keeps recent
    answers (`--cache-bytes`, 64 MiB by default): `Server-Timing` then says
    `cache;desc="hit"` or `"miss"`.

    **CORS.** Off by default: no CORS header at all. With `--cors-origin`
    (an origin, repeatable, or `*`), `OPTIONS` on the two `/v1/` endpoints
    is a preflight (204 with `Access-Control-Allow-Origin`, `-Methods`,
    `-Headers` and `-Max-Age`), and every answer, errors included, carries
    `Access-Control-Allow-Origin` (the request's `Origin` if listed, or
    `*`), `Access-Control-Expose-Headers: ETag, Server-Timing` and
    `Vary: Origin`. An origin not in the list gets no CORS header.

    **Slow and hostile clients.** Connections, uploads and sending run on
    one I/O thread; shading on compute threads fed only with complete
    requests, so `/healthz`, `/readyz` and `/metrics` never wait behind a
    render. Only a POST to `/v1/render` or `/v1/intensities` reads a body:
    any other request that announces one is 413 before a byte of it is read,
    and the connection is closed. A request line and headers not complete
    within `--header-timeout` seconds (10) of the connection's start (or of
    the previous answer on a kept-alive connection) get 408 and the
    connection is closed; so do the oldest such connections when the server
    is over `--max-connections` (the probes are still let in). An upload or
    a download that moves fewer than `--min-rate` bytes a second (1024) over
    a window of `--min-rate-window` seconds (10) is closed. The deadline
    counts from the request's arrival. With tokens, `OPTIONS` (a CORS
    preflight, which a browser sends without a token) is open, and after
    `--auth-fail-limit` 401s in a minute (10) from one address its requests
    are 429 with `Retry-After` for the rest of that minute, whatever token
    they carry. TLS (`--tls-cert`, `--tls-key`) is TLS 1.2 and 1.3 with
    forward-secret AEAD suites only (`--tls-priorities` for another GnuTLS
    priority string). `--log-format json` makes the access log one JSON
    object a line.

    **Streamed answers.** A `/v1/intensities` answer to a POST body of
    256 KiB or more over HTTP/1.1 is sent as it is printed, with
    `Transfer-Encoding: chunked` instead of `Content-Length`: the same
    bytes and `ETag`, but not kept in the server's response cache, and its
    `Server-Timing` has `parse;dur=…`, `first;dur=…` (the time to its first
    blocks) and `path;desc=…`, with no `encode` (the headers go before the
    rest is made). Should the server fail after the first byte (it is
    stopping, or out of memory), the connection is closed without the
    final chunk: the client sees an incomplete transfer, never a short
    answer passed off as whole. A `/v1/render` PNG or EXR (GET or POST)
    whose compressed file is over a quarter of `--max-answer-memory` is
    streamed too, made again block by block as it is sent: it keeps its
    `Content-Length` (the file is compressed once before the headers, for
    the lengths its format puts first) and its bytes and `ETag`, is not
    kept in the response cache, and has the same `Server-Timing` as a
    streamed intensities answer; a failure after the first byte closes the
    connection before `Content-Length` bytes. A smaller image, and every
    HEAD, is answered whole as before.

    **Numbers.** Every number must be finite (`1e999` parses to infinity
    and is rejected); a number is an integer when its value is integral
    (`512`, `512.0` and `5.12e2` are the same), as in JSON Schema 2020-12.
    Unbounded quantities are written here with the largest finite double as
    their maximum, so that a validator rejects infinity too.
  contact:
    name: The phongd maintainers
  license:
    name: MIT
    identifier: MIT
servers:
  - url: http://127.0.0.1:8080
    description: "`make run`; the port is `--port` / `PHONGD_PORT`."
tags:
  - name: shading
    description: The two computations.
  - name: operations
    description: Health, readiness, metrics and this document.
  - name: playground
    description: The page that edits a scene and shows its render as it changes.
paths:
  /v1/render:
    post:
      tags: [shading]
      operationId: render
      security: [{}, {bearerAuth: []}]
      summary: Render the scene to a PNG.
      description: |
        The image (or only the `image.region` rectangle of it), as an RGB or
        RGBA (`image.alpha`) PNG of `image.bit_depth` bits per channel. An
        `"srgb"` image carries an `sRGB` chunk; a `"linear"` one carries no
        colour-space chunk. With `"format": "exr"` (1.1) the answer is
        `image/x-exr`: an OpenEXR scanline file with channels R, G, B (and A
        with `alpha`), half (`bit_depth` 16, the default) or float (32),
        holding the unclamped linear mean of each pixel's samples
        (premultiplied with alpha), ZIP-compressed, its data window the
        region and its display window the full image. `image.term` (1.1)
        shows one term of the lighting alone in place of `I`. `points` and
        `terms` are not accepted here (422 at `/points`, `/terms`). An error
        never leaves a partial image.
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/Scene'
            examples:
              default:
                summary: The default scene (white-ish sphere, default lights)
                value: {"sphere": {}}
              spot:
                summary: A spot light with Blinn-Phong specular
                value:
                  sphere: {center: [0, 0, 0], radius: 1}
                  material: {specular: [0.5, 0.5, 0.5], shininess: 32}
                  lights:
                    - {type: spot, position: [0, 3, 3], direction: [0, -1, -1], cutoff: 25, exponent: 8}
                  model: {specular: blinn-phong}
                  image: {width: 256, height: 256}
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '429':
          $ref: '#/components/responses/TooManyFailures'
        '200':
          description: 'The image: PNG, or OpenEXR with `"format": "exr"`.'
          headers:
            Content-Length:
              $ref: '#/components/headers/Content-Length'
            ETag:
              $ref: '#/components/headers/ETag'
            Server-Timing:
              $ref: '#/components/headers/Server-Timing'
          content:
            image/png:
              schema:
                type: string
                contentMediaType: image/png
            image/x-exr:
              schema:
                type: string
                contentMediaType: image/x-exr
        '304':
          $ref: '#/components/responses/NotModifiedPost'
        '400':
          $ref: '#/components/responses/InvalidJson'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/InvalidScene'
        '503':
          $ref: '#/components/responses/OverloadedOrDeadline'
        '500':
          $ref: '#/components/responses/Internal'
    get:
      tags: [shading]
      operationId: renderGet
      security: [{}, {bearerAuth: []}]
      summary: Render the scene to a PNG, the scene in the URL.
      description: |
        The same answer as `POST /v1/render`, byte for byte, for the scene given
        as the query parameter `scene` (base64url of its JSON). Cacheable:
        the 200 carries `ETag` and `Cache-Control`, and `If-None-Match` with
        the tag gives 304.
      parameters:
        - $ref: '#/components/parameters/Scene'
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The PNG image, as the POST's.
          headers:
            Content-Length:
              $ref: '#/components/headers/Content-Length'
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Server-Timing:
              $ref: '#/components/headers/Server-Timing'
          content:
            image/png:
              schema:
                type: string
                contentMediaType: image/png
            image/x-exr:
              schema:
                type: string
                contentMediaType: image/x-exr
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/InvalidQuery'
        '414':
          $ref: '#/components/responses/UriTooLong'
        '422':
          $ref: '#/components/responses/InvalidScene'
        '503':
          $ref: '#/components/responses/Overloaded'
        '500':
          $ref: '#/components/responses/Internal'
    head:
      tags: [shading]
      operationId: renderHead
      security: [{}, {bearerAuth: []}]
      summary: Render the scene to a PNG, the scene in the URL, headers only.
      description: The status and headers of `GET /v1/render?scene=…`, without the body.
      parameters:
        - $ref: '#/components/parameters/Scene'
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: As GET, without the body.
          headers:
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          description: As GET (a bad or missing `scene`), without the body.
        '414':
          description: As GET (the URL is too long), without the body.
        '422':
          description: As GET (the scene breaks the contract), without the body.
    options:
      tags: [shading]
      operationId: renderOptions
      security: []
      summary: The methods of /v1/render; a CORS preflight.
      description: |
        204 with `Allow`. When the server allows the request's `Origin`
        (`--cors-origin`), also the CORS preflight headers; otherwise none
        of them.
      parameters:
        - $ref: '#/components/parameters/Origin'
      responses:
        '204':
          $ref: '#/components/responses/Preflight'
        '414':
          $ref: '#/components/responses/UriTooLong'
  /v1/intensities:
    post:
      tags: [shading]
      operationId: intensities
      security: [{}, {bearerAuth: []}]
      summary: The intensities at given points of the sphere.
      description: |
        Each point `p` is projected radially onto the sphere,
        `P = C + r norm(p - C)`, and shaded as a pixel whose ray hits `P`
        would be. The answer has one clamped `[r, g, b]` per point, in
        order; with `"terms": true` also the unclamped sums of the four
        terms. Every number is printed so that it reads back as the same
        double.

        Since 1.2.0 every number is correctly rounded: the exact real value
        of the contract's formulas on the request's doubles (the projection
        of the point included), rounded once to the nearest double, ties to
        even, with no absolute tolerance near 0 (a term beyond the double
        range is the largest double). A point within 1e-14 of a
        discontinuity (a grazing light, a cone's edge, `L + V = 0`, the
        inside test) gets the correctly rounded values of the side its
        exact value lies on, or of the threshold's side where no 8192-bit
        evaluation can tell. The same request gives the same bits on every
        machine. The cost is close to the 1.1 arithmetic per point where
        the CPU has FMA and AVX2, a few times it elsewhere
        (`bench/EXACT.md`); the rendered images are unchanged.
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/IntensitiesRequest'
            examples:
              two-points:
                summary: Two points with the terms
                value:
                  sphere: {}
                  points: [[0, 0, 1], [0.6, 0.8, 0]]
                  terms: true
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '429':
          $ref: '#/components/responses/TooManyFailures'
        '200':
          description: The intensities.
          headers:
            Content-Length:
              $ref: '#/components/headers/Content-Length'
            ETag:
              $ref: '#/components/headers/ETag'
            Server-Timing:
              $ref: '#/components/headers/Server-Timing'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/IntensitiesResponse'
        '304':
          $ref: '#/components/responses/NotModifiedPost'
        '400':
          $ref: '#/components/responses/InvalidJson'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/InvalidScene'
        '503':
          $ref: '#/components/responses/OverloadedOrDeadline'
        '500':
          $ref: '#/components/responses/Internal'
    get:
      tags: [shading]
      operationId: intensitiesGet
      security: [{}, {bearerAuth: []}]
      summary: The intensities at given points, the scene in the URL.
      description: |
        The same answer as `POST /v1/intensities`, byte for byte, for the scene given
        as the query parameter `scene` (base64url of its JSON). Cacheable:
        the 200 carries `ETag` and `Cache-Control`, and `If-None-Match` with
        the tag gives 304.
      parameters:
        - $ref: '#/components/parameters/Scene'
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The intensities, as the POST's.
          headers:
            Content-Length:
              $ref: '#/components/headers/Content-Length'
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
            Server-Timing:
              $ref: '#/components/headers/Server-Timing'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/IntensitiesResponse'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/InvalidQuery'
        '414':
          $ref: '#/components/responses/UriTooLong'
        '422':
          $ref: '#/components/responses/InvalidScene'
        '503':
          $ref: '#/components/responses/Overloaded'
        '500':
          $ref: '#/components/responses/Internal'
    head:
      tags: [shading]
      operationId: intensitiesHead
      security: [{}, {bearerAuth: []}]
      summary: The intensities at given points, the scene in the URL, headers only.
      description: The status and headers of `GET /v1/intensities?scene=…`, without the body.
      parameters:
        - $ref: '#/components/parameters/Scene'
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: As GET, without the body.
          headers:
            ETag:
              $ref: '#/components/headers/ETag'
            Cache-Control:
              $ref: '#/components/headers/Cache-Control'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          description: As GET (a bad or missing `scene`), without the body.
        '414':
          description: As GET (the URL is too long), without the body.
        '422':
          description: As GET (the scene breaks the contract), without the body.
    options:
      tags: [shading]
      operationId: intensitiesOptions
      security: []
      summary: The methods of /v1/intensities; a CORS preflight.
      description: |
        204 with `Allow`. When the server allows the request's `Origin`
        (`--cors-origin`), also the CORS preflight headers; otherwise none
        of them.
      parameters:
        - $ref: '#/components/parameters/Origin'
      responses:
        '204':
          $ref: '#/components/responses/Preflight'
        '414':
          $ref: '#/components/responses/UriTooLong'
  /healthz:
    get:
      tags: [operations]
      operationId: healthz
      summary: Liveness.
      description: |
        200 `ok` whenever the process serves HTTP at all, draining included.
        Always open: no access token is asked for, even on a server that has
        tokens. Answered on the server's I/O thread, never behind a render.
        A request that announces a body, of any size, is 413 before the
        body is read, and the connection is closed.
      security: []
      responses:
        '200':
          $ref: '#/components/responses/Ok'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
    head:
      tags: [operations]
      operationId: healthzHead
      summary: Liveness, headers only.
      description: The status and headers of `GET /healthz`, without the body.
      security: []
      responses:
        '200':
          description: As GET, without the body.
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
  /readyz:
    get:
      tags: [operations]
      operationId: readyz
      summary: Readiness.
      description: |
        200 `ready` while the server accepts new work; 503 (a problem, with
        `Retry-After`) from the moment it received SIGTERM or SIGINT and
        drains the requests in flight, so that a load balancer stops sending
        it traffic. `/healthz` stays 200 while draining. Always open, like
        `/healthz`.
      security: []
      responses:
        '200':
          description: Serving.
          content:
            text/plain:
              schema:
                type: string
                pattern: '^ready\n?$'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '503':
          $ref: '#/components/responses/Overloaded'
    head:
      tags: [operations]
      operationId: readyzHead
      summary: Readiness, headers only.
      description: The status and headers of `GET /readyz`, without the body.
      security: []
      responses:
        '200':
          description: As GET, without the body.
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
        '503':
          description: As GET, without the body.
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics.
      description: |
        The Prometheus text exposition format, version 0.0.4:
        `phongd_requests_total{endpoint,code}` (counter),
        `phongd_request_duration_seconds{endpoint}` (histogram; render
        seconds are those of `endpoint="render"`),
        `phongd_pixels_shaded_total` (counter),
        `phongd_deadline_exceeded_total` and `phongd_client_gone_total`
        (counters: requests abandoned at the deadline, and because the
        client closed the connection),
        `phongd_inflight_requests` (gauge) and `phongd_build_info{version}`
        (gauge, 1). Errors by status are the `code` label of
        `phongd_requests_total`.
      security: [{}, {bearerAuth: []}]
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '429':
          $ref: '#/components/responses/TooManyFailures'
        '200':
          description: The metrics.
          content:
            text/plain; version=0.0.4:
              schema:
                type: string
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
    head:
      tags: [operations]
      operationId: metricsHead
      summary: Metrics, headers only.
      description: The status and headers of `GET /metrics`, without the body.
      security: [{}, {bearerAuth: []}]
      responses:
        '401':
          description: As GET, without the body.
        '200':
          description: As GET, without the body.
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
  /v1/openapi.yaml:
    get:
      tags: [operations]
      operationId: openapi
      summary: This document.
      description: The document `api/openapi.yaml`, embedded in the binary at build time.
      security: [{}, {bearerAuth: []}]
      responses:
        '401':
          $ref: '#/components/responses/Unauthorized'
        '429':
          $ref: '#/components/responses/TooManyFailures'
        '200':
          description: The OpenAPI document.
          content:
            application/yaml:
              schema:
                type: string
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
    head:
      tags: [operations]
      operationId: openapiHead
      summary: This document, headers only.
      description: The status and headers of `GET /v1/openapi.yaml`, without the body.
      security: [{}, {bearerAuth: []}]
      responses:
        '401':
          description: As GET, without the body.
        '200':
          description: As GET, without the body.
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
  /:
    get:
      tags: [playground]
      operationId: playground
      summary: The playground, a page for the browser.
      description: |
        An HTML page (its script, styles and icon under `/ui/`, embedded in
        the binary at build time) that edits a scene with controls or as
        text and renders it with `POST /v1/render` as it changes, probes it
        with `POST /v1/intensities`, and shows the problems. It loads
        nothing from another host. Open, like the health endpoints: a
        browser cannot add a token to a navigation, so the page asks for
        one when an API request is answered 401 and sends it itself.
      security: []
      responses:
        '200':
          description: The page.
          headers:
            Content-Security-Policy:
              $ref: '#/components/headers/Content-Security-Policy'
          content:
            text/html:
              schema:
                type: string
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
    head:
      tags: [playground]
      operationId: playgroundHead
      summary: The playground, headers only.
      description: The status and headers of `GET /`, without the body.
      security: []
      responses:
        '200':
          description: As GET, without the body.
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
  /ui/{file}:
    get:
      tags: [playground]
      operationId: playgroundFile
      summary: A file of the playground.
      description: |
        The page's script (`text/javascript`), styles (`text/css`) and icon
        (`image/svg+xml`); any other name under `/ui/` is 404. Open, as `/`.
      security: []
      parameters:
        - name: file
          in: path
          required: true
          description: The file's name.
          schema:
            type: string
            enum: [app.js, style.css, icon.svg]
      responses:
        '200':
          description: The file.
          headers:
            Content-Security-Policy:
              $ref: '#/components/headers/Content-Security-Policy'
          content:
            text/javascript:
              schema:
                type: string
            text/css:
              schema:
                type: string
            image/svg+xml:
              schema:
                type: string
        '404':
          $ref: '#/components/responses/NotFound'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
    head:
      tags: [playground]
      operationId: playgroundFileHead
      summary: A file of the playground, headers only.
      description: The status and headers of `GET /ui/{file}`, without the body.
      security: []
      parameters:
        - name: file
          in: path
          required: true
          description: The file's name.
          schema:
            type: string
            enum: [app.js, style.css, icon.svg]
      responses:
        '200':
          description: As GET, without the body.
        '404':
          $ref: '#/components/responses/NotFound'
        '413':
          $ref: '#/components/responses/BodyTooLarge'
        '408':
          $ref: '#/components/responses/RequestTimeout'
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: |
        An access token, sent as `Authorization: Bearer TOKEN` (contract
        1.1). Tokens are the server's configuration: a server started
        without them asks for none, and one started with them answers a
        request without a valid token with 401 and `WWW-Authenticate:
        Bearer`. So every operation but `/healthz` and `/readyz` lists two
        alternatives, no token (`{}`) or this one, and the two health
        endpoints list none (`security: []`): they are always open.
        The tokens are those of `--auth-token-file` (one a line, reread on
        SIGHUP); `/metrics` is open too with `--metrics-public`. The 401
        carries `WWW-Authenticate: Bearer realm="phongd"`.
  headers:
    WWW-Authenticate:
      description: '`Bearer realm="phongd"`, with `error="invalid_token"` when a token was sent but is not valid (RFC 6750).'
      schema:
        type: string
        pattern: '^Bearer realm="phongd"'
    Content-Length:
      description: Every response carries its length; keep-alive works.
      schema:
        type: integer
        minimum: 0
    Content-Security-Policy:
      description: |
        On the playground's files only: `default-src 'none'; script-src
        'self'; style-src 'self'; img-src 'self' blob: data:; connect-src
        'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'`.
      schema:
        type: string
    Server-Timing:
      description: |
        W3C Server-Timing: the stages of this request in milliseconds,
        `parse;dur=…` (JSON to validated scene), `shade;dur=…` (the core;
        for a PNG, shaded and deflated a block at a time, the time the
        request's own thread spent shading), `encode;dur=…` (PNG or JSON:
        the rest), and `path;desc=…`, the arithmetic the
        core used for an image (`double` or `float`; `double` for
        intensities); with the response cache on (`--cache-bytes`),
        `cache;desc="miss"` after a computation, or only `parse;dur=…` and
        `cache;desc="hit"` for an answer from the cache (nothing shaded).
        A streamed intensities answer or image (see the description's
        "Streamed answers") has `parse;dur=…`, `first;dur=…` (until its
        first blocks were ready) and `path;desc=…` only.
      schema:
        type: string
      example: parse;dur=0.041, shade;dur=0.512, encode;dur=0.388, path;desc=float
    ETag:
      description: |
        A strong entity-tag: the XXH3-128 hash of the server's version and
        the normalized scene (defaults filled in, numbers by value, the
        endpoint), 32 lowercase hex digits in quotes. Two requests that mean
        the same scene on the same server version share it.
      schema:
        type: string
        pattern: '^"[0-9a-f]{32}"$'
      example: '"06697dcec64c4545e5c4cea191fe4238"'
    Cache-Control:
      description: |
        `public, max-age=86400` on a GET's (or HEAD's) 200 and 304: the answer
        for a URL changes only with the server's version, which the ETag
        includes, so a day's freshness and then a cheap revalidation. On a
        server with access tokens it is `private, max-age=86400`: the
        client's own cache may keep it, a shared cache (a proxy, a CDN) must
        not (RFC 9111 §5.2.2.7).
      schema:
        type: string
        enum: ['public, max-age=86400', 'private, max-age=86400']
    Vary:
      description: |
        `Origin` on every answer while CORS is on (`--cors-origin`);
        `Authorization` on every answer of a server with access tokens;
        `Origin, Authorization` with both.
      schema:
        type: string
        enum: [Origin, Authorization, 'Origin, Authorization']
    Access-Control-Allow-Origin:
      description: The request's `Origin` when the server allows it, or `*` when it allows any.
      schema:
        type: string
    Access-Control-Allow-Methods:
      description: The methods of the path, as `Allow`.
      schema:
        type: string
        const: GET, HEAD, POST, OPTIONS
    Access-Control-Allow-Headers:
      description: The request headers a page may send.
      schema:
        type: string
        const: Content-Type, Authorization, If-None-Match
    Access-Control-Max-Age:
      description: Seconds a browser may keep the preflight's answer.
      schema:
        type: integer
        const: 86400
    Retry-After:
      description: Seconds after which to try again (an integer, RFC 9110).
      schema:
        type: integer
        minimum: 1
    Allow:
      description: The methods the path serves.
      schema:
        type: string
      examples:
        api:
          value: GET, HEAD, POST, OPTIONS
        get:
          value: GET, HEAD
  parameters:
    Scene:
      name: scene
      in: query
      required: true
      description: |
        The scene: the base64url (RFC 4648 §5: `A-Z a-z 0-9 - _`) of its JSON
        bytes, `=` padding optional (percent-escaped or not). The only query
        parameter: another one is 400.
      schema:
        type: string
        pattern: '^[A-Za-z0-9_-]+={0,2}$'
      example: eyJzcGhlcmUiOnt9fQ
    IfNoneMatch:
      name: If-None-Match
      in: header
      required: false
      description: |
        Entity-tags from earlier answers (a list, weak ones allowed, or
        `*`). When one matches this scene's tag the answer is 304, no body.
      schema:
        type: string
      example: '"06697dcec64c4545e5c4cea191fe4238"'
    Origin:
      name: Origin
      in: header
      required: false
      description: The page's origin; CORS headers are sent only for an allowed one.
      schema:
        type: string
      example: https://app.example
  responses:
    Ok:
      description: The process is up.
      content:
        text/plain:
          schema:
            type: string
            pattern: '^ok\n?$'
    NotModified:
      description: |
        The scene's tag is in `If-None-Match`: no body, the ETag and
        Cache-Control the 200 would have had, and nothing was shaded.
      headers:
        ETag:
          $ref: '#/components/headers/ETag'
        Cache-Control:
          $ref: '#/components/headers/Cache-Control'
    NotModifiedPost:
      description: |
        The scene's tag is in `If-None-Match`: no body, the ETag, and nothing
        was shaded (a render is a safe computation, so a POST is answered
        304 as a GET is).
      headers:
        ETag:
          $ref: '#/components/headers/ETag'
    Preflight:
      description: |
        `Allow`; and with an allowed `Origin` (`--cors-origin`) the CORS
        preflight headers and `Vary: Origin`.
      headers:
        Allow:
          $ref: '#/components/headers/Allow'
        Access-Control-Allow-Origin:
          $ref: '#/components/headers/Access-Control-Allow-Origin'
        Access-Control-Allow-Methods:
          $ref: '#/components/headers/Access-Control-Allow-Methods'
        Access-Control-Allow-Headers:
          $ref: '#/components/headers/Access-Control-Allow-Headers'
        Access-Control-Max-Age:
          $ref: '#/components/headers/Access-Control-Max-Age'
        Vary:
          $ref: '#/components/headers/Vary'
    InvalidQuery:
      description: |
        `scene` is missing, given twice, empty or not base64url, or the query
        has another parameter (`urn:phongd:problem:invalid-query`); or the
        decoded bytes are not JSON, as for a POST body
        (`urn:phongd:problem:invalid-json`). The pointer is `""`.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type:
                    enum: ['urn:phongd:problem:invalid-query', 'urn:phongd:problem:invalid-json']
                  status: {const: 400}
    UriTooLong:
      description: |
        The URL (path and query, as sent) is longer than the server's limit
        (`--max-url`, 16 KiB by default), or its scene decodes to more than
        the body limit. Send the scene in a POST body instead.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:uri-too-long'}
                  status: {const: 414}
    InvalidJson:
      description: The body is not JSON, not UTF-8 (or has a byte-order mark), has trailing bytes after the value, or has a duplicate key.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:invalid-json'}
                  status: {const: 400}
    BodyTooLarge:
      description: The body (declared by Content-Length or as received) is larger than the server's body limit (`--max-body`, 8 MiB by default). The server stops reading it.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:body-too-large'}
                  status: {const: 413}
    RequestTimeout:
      description: The request line and headers did not all arrive within `--header-timeout` seconds (10 by default) of the connection's start or of the previous answer on it, or the server was over `--max-connections` and this was among the oldest connections still sending headers. The connection is closed after it (over TLS it is closed without an answer).
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:request-timeout'}
                  status: {const: 408}
    TooManyFailures:
      description: This client address had `--auth-fail-limit` 401s (10 by default) within a minute; until that minute ends its requests are refused without their token being looked at. `Retry-After` says when the minute ends.
      headers:
        Retry-After:
          $ref: '#/components/headers/Retry-After'
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:too-many-failures'}
                  status: {const: 429}
    UnsupportedMediaType:
      description: The Content-Type is not `application/json` (parameters such as `; charset=utf-8` are allowed), or is missing.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:unsupported-media-type'}
                  status: {const: 415}
    InvalidScene:
      description: Valid JSON that breaks the contract (wrong type, out of range, unknown key, degenerate geometry, over a server limit); `pointer` names the member.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:invalid-scene'}
                  status: {const: 422}
          example:
            type: urn:phongd:problem:invalid-scene
            title: Scene breaks the contract
            status: 422
            detail: 'unknown key `positon` in a point light: did you mean `position`?'
            pointer: /lights/0/positon
    NotFound:
      description: No such path.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:not-found'}
                  status: {const: 404}
    MethodNotAllowed:
      description: The path exists but does not serve this method.
      headers:
        Allow:
          $ref: '#/components/headers/Allow'
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:method-not-allowed'}
                  status: {const: 405}
    Overloaded:
      description: The server is saturated (compute slots all taken, `--max-inflight`; connections at `--max-connections`; request bodies in memory at `--max-body-memory`; answers waiting for slow clients at `--max-answer-memory`) or draining after SIGTERM; nothing was computed. Try again after `Retry-After` seconds.
      headers:
        Retry-After:
          $ref: '#/components/headers/Retry-After'
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:overloaded'}
                  status: {const: 503}
    OverloadedOrDeadline:
      description: Either the server is saturated or draining (`urn:phongd:problem:overloaded`; nothing was computed), or the request was still being worked on at the server's deadline (`--deadline`, 30 s by default, counted from the request's arrival) and was abandoned (`urn:phongd:problem:deadline`; nothing partial is sent; `Retry-After` is the deadline in seconds).
      headers:
        Retry-After:
          $ref: '#/components/headers/Retry-After'
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {enum: ['urn:phongd:problem:overloaded', 'urn:phongd:problem:deadline']}
                  status: {const: 503}
    Unauthorized:
      description: The server requires access tokens (`--auth-token-file`) and the request has no valid `Authorization` `Bearer` token. Decided from the headers alone, before the path is looked at and before any body is read.
      headers:
        WWW-Authenticate:
          $ref: '#/components/headers/WWW-Authenticate'
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:unauthorized'}
                  status: {const: 401}
    Internal:
      description: The server failed (for example, out of memory); nothing partial was sent.
      content:
        application/problem+json:
          schema:
            allOf:
              - $ref: '#/components/schemas/Problem'
              - properties:
                  type: {const: 'urn:phongd:problem:internal'}
                  status: {const: 500}
  schemas:
    Problem:
      description: An RFC 9457 problem details object.
      type: object
      required: [type, title, status, detail, pointer]
      additionalProperties: false
      properties:
        type:
          description: A URN naming the kind of problem, one per status but 400 (a body that is not JSON, a query that holds no scene) and 503 (`overloaded` and `deadline`).
          type: string
          enum:
            - urn:phongd:problem:invalid-json
            - urn:phongd:problem:invalid-query
            - urn:phongd:problem:unauthorized
            - urn:phongd:problem:body-too-large
            - urn:phongd:problem:uri-too-long
            - urn:phongd:problem:unsupported-media-type
            - urn:phongd:problem:invalid-scene
            - urn:phongd:problem:not-found
            - urn:phongd:problem:method-not-allowed
            - urn:phongd:problem:overloaded
            - urn:phongd:problem:deadline
            - urn:phongd:problem:internal
        title:
          description: A short summary, fixed per type.
          type: string
        status:
          description: The HTTP status code, repeated.
          type: integer
          enum: [400, 401, 404, 405, 413, 414, 415, 422, 500, 503]
        detail:
          description: 'A sentence a person understands: what was expected, what was found (for an unknown key, the closest valid key).'
          type: string
        pointer:
          description: The RFC 6901 JSON Pointer of the offending member (`~0` for `~`, `~1` for `/`); `""` is the whole body, and is what problems that concern no member carry.
          type: string
          format: json-pointer
    Finite:
      description: A finite number.
      type: number
      minimum: -1.7976931348623157e+308
      maximum: 1.7976931348623157e+308
    NonNegative:
      description: A finite number >= 0.
      type: number
      minimum: 0
      maximum: 1.7976931348623157e+308
    Coordinate:
      description: A coordinate of a position, point, direction or `up`; at most 1e100 in magnitude.
      type: number
      minimum: -1.0e+100
      maximum: 1.0e+100
    Position:
      description: A point in world coordinates.
      type: array
      minItems: 3
      maxItems: 3
      items:
        $ref: '#/components/schemas/Coordinate'
    Direction:
      description: A direction in world coordinates; must not be the zero vector (422, rule not expressed by the schema). Need not be normalised.
      type: array
      minItems: 3
      maxItems: 3
      items:
        $ref: '#/components/schemas/Coordinate'
    Color:
      description: A linear RGB colour or coefficient, each channel >= 0 and finite; values above 1 are allowed (intensities are clamped at the end).
      type: array
      minItems: 3
      maxItems: 3
      items:
        $ref: '#/components/schemas/NonNegative'
    Attenuation:
      description: '`[kc, kl, kq]`: `att = 1 / (kc + kl d + kq d²)`; each >= 0, not all zero (422 at the array, rule not expressed by the schema).'
      type: array
      minItems: 3
      maxItems: 3
      items:
        $ref: '#/components/schemas/NonNegative'
      default: [1, 0, 0]
    Sphere:
      type: object
      additionalProperties: false
      properties:
        center:
          $ref: '#/components/schemas/Position'
          default: [0, 0, 0]
        radius:
          description: World units, 1e-100 to 1e100.
          type: number
          minimum: 1.0e-100
          maximum: 1.0e+100
          default: 1
    Material:
      type: object
      additionalProperties: false
      properties:
        ambient:
          $ref: '#/components/schemas/Color'
          description: ka
          default: [0.2, 0.2, 0.2]
        diffuse:
          $ref: '#/components/schemas/Color'
          description: kd
          default: [0.8, 0.8, 0.8]
        specular:
          $ref: '#/components/schemas/Color'
          description: ks
          default: [0, 0, 0]
        shininess:
          description: The specular exponent; `x ^ 0 = 1` for every `x >= 0`.
          $ref: '#/components/schemas/NonNegative'
          default: 0
        emission:
          $ref: '#/components/schemas/Color'
          description: ke
          default: [0, 0, 0]
    Lights:
      description: |
        At most the server's light limit (64 by default; more is 422 at
        `/lights`). Left out, the scene has two lights:
        `{"type": "ambient", "color": [0.2, 0.2, 0.2]}` and a directional
        light with ambient `[0, 0, 0]` and diffuse and specular `[1, 1, 1]`
        shining from the eye towards `look_at` (its `direction` is
        `look_at - eye`). `[]` means no light at all.
      type: array
      items:
        $ref: '#/components/schemas/Light'
    Light:
      description: One light; `type` is required and each type accepts only its own keys.
      oneOf:
        - $ref: '#/components/schemas/AmbientLight'
        - $ref: '#/components/schemas/DirectionalLight'
        - $ref: '#/components/schemas/PointLight'
        - $ref: '#/components/schemas/SpotLight'
      discriminator:
        propertyName: type
        mapping:
          ambient: '#/components/schemas/AmbientLight'
          directional: '#/components/schemas/DirectionalLight'
          point: '#/components/schemas/PointLight'
          spot: '#/components/schemas/SpotLight'
    AmbientLight:
      description: Contributes `ka ⊙ color` and nothing else.
      type: object
      required: [type]
      additionalProperties: false
      properties:
        type:
          const: ambient
        color:
          $ref: '#/components/schemas/Color'
          default: [0.2, 0.2, 0.2]
    DirectionalLight:
      description: A light at infinity; `L = norm(-direction)`, no attenuation.
      type: object
      required: [type]
      additionalProperties: false
      properties:
        type:
          const: directional
        direction:
          $ref: '#/components/schemas/Direction'
          description: The direction the light travels in; non-zero.
          default: [-1, -1, -1]
        ambient:
          $ref: '#/components/schemas/Color'
          default: [0, 0, 0]
        diffuse:
          $ref: '#/components/schemas/Color'
          default: [1, 1, 1]
        specular:
          $ref: '#/components/schemas/Color'
          default: [1, 1, 1]
    PointLight:
      description: A positional light with attenuation; a light at distance 0 from the shaded point contributes nothing.
      type: object
      required: [type]
      additionalProperties: false
      properties:
        type:
          const: point
        position:
          $ref: '#/components/schemas/Position'
          default: [5, 5, 5]
        attenuation:
          $ref: '#/components/schemas/Attenuation'
        ambient:
          $ref: '#/components/schemas/Color'
          default: [0, 0, 0]
        diffuse:
          $ref: '#/components/schemas/Color'
          default: [1, 1, 1]
        specular:
          $ref: '#/components/schemas/Color'
          default: [1, 1, 1]
    SpotLight:
      description: A point light with a cone; `spot = 1` when `cutoff = 180`, 0 outside the cone, else `(-L · norm(direction)) ^ exponent`.
      type: object
      required: [type]
      additionalProperties: false
      properties:
        type:
          const: spot
        position:
          $ref: '#/components/schemas/Position'
          default: [0, 5, 5]
        direction:
          $ref: '#/components/schemas/Direction'
          description: The axis of the cone; non-zero.
          default: [0, -1, -1]
        cutoff:
          description: The half-angle of the cone in degrees, in [0, 90], or exactly 180 (no cone).
          anyOf:
            - type: number
              minimum: 0
              maximum: 90
            - type: number
              const: 180
          default: 30
        exponent:
          $ref: '#/components/schemas/NonNegative'
          default: 0
        attenuation:
          $ref: '#/components/schemas/Attenuation'
        ambient:
          $ref: '#/components/schemas/Color'
          default: [0, 0, 0]
        diffuse:
          $ref: '#/components/schemas/Color'
          default: [1, 1, 1]
        specular:
          $ref: '#/components/schemas/Color'
          default: [1, 1, 1]
    Camera:
      description: |
        `look_at - eye` must be non-zero (422 at `/camera/look_at`) and `up`
        non-zero and not parallel to it (422 at `/camera/up`). `fov` and
        `view_height` are checked even when the projection does not use them.
      type: object
      additionalProperties: false
      properties:
        projection:
          type: string
          enum: [perspective, orthographic]
          default: perspective
        eye:
          $ref: '#/components/schemas/Position'
          description: Default `sphere.center + (0, 0, 4 * sphere.radius)`.
        look_at:
          $ref: '#/components/schemas/Position'
          description: Default `sphere.center`.
        up:
          $ref: '#/components/schemas/Direction'
          default: [0, 1, 0]
        fov:
          description: Vertical field of view in degrees, perspective only.
          type: number
          exclusiveMinimum: 0
          exclusiveMaximum: 180
          default: 45
        view_height:
          description: The height of the view in world units, orthographic only.
          type: number
          exclusiveMinimum: 0
          maximum: 1.0e+100
          default: 2.5
    Model:
      type: object
      additionalProperties: false
      properties:
        specular:
          type: string
          enum: [phong, blinn-phong]
          default: phong
        local_viewer:
          description: '`V = norm(E - P)` when true and perspective; `V = -w` (viewer at infinity) when false or orthographic.'
          type: boolean
          default: true
    Image:
      description: '`width * height` at most the server''s pixel limit (`--max-pixels`, 16 777 216 by default; 422 at `/image`).'
      type: object
      additionalProperties: false
      properties:
        width:
          type: integer
          minimum: 1
          default: 512
        height:
          type: integer
          minimum: 1
          default: 512
        background:
          $ref: '#/components/schemas/Color'
          description: Shown where a sample misses the sphere; clamped to [0, 1] and encoded like the sphere.
          default: [0, 0, 0]
        samples:
          description: '`k`: `k × k` samples per pixel.'
          type: integer
          minimum: 1
          maximum: 16
          default: 1
        bit_depth:
          description: 'Bits per channel: 8 or 16 for `"png"` (default 8), 16 (half) or 32 (float) for `"exr"` (default 16); any other pairing is 422 at `/image/bit_depth` (1.1).'
          type: integer
          enum: [8, 16, 32]
          default: 8
        encoding:
          description: '`srgb` applies the IEC 61966-2-1 transfer function and writes an `sRGB` chunk; `linear` writes the values as they are, with no colour-space chunk. `"exr"` is always linear: `srgb` with it is 422 at `/image/encoding` (1.1).'
          type: string
          enum: [linear, srgb]
          default: linear
        alpha:
          description: RGBA with alpha = the fraction of samples that hit the sphere (straight alpha).
          type: boolean
          default: false
        region:
          description: '`[x, y, w, h]`: only this rectangle of the full image, pixel for pixel the same as in the full render; must lie inside the image (`x + w <= width`, `y + h <= height`; 422 at `/image/region`). Default: the whole image, `[0, 0, width, height]`.'
          type: array
          minItems: 4
          maxItems: 4
          prefixItems:
            - type: integer
              minimum: 0
            - type: integer
              minimum: 0
            - type: integer
              minimum: 1
            - type: integer
              minimum: 1
          # maxItems already allows no fifth member; `items` says what every
          # member is for a reader or tool that does not know prefixItems.
          items:
            type: integer
            minimum: 0
        format:
          description: '`png` (`image/png`) or `exr` (`image/x-exr`: OpenEXR, the unclamped linear radiance, half or float per `bit_depth`) (1.1).'
          type: string
          enum: [png, exr]
          default: png
        term:
          description: '`all` shows `I`; `emission`, `ambient`, `diffuse` or `specular` shows that term alone in its place (each with `att * spot` as in `I`), clamped, averaged and encoded exactly as `I` is; the background is unchanged (1.1). Only `/v1/render` draws it; on `/v1/intensities` use `terms`.'
          type: string
          enum: [all, emission, ambient, diffuse, specular]
          default: all
    Scene:
      description: 'A scene for `/v1/render`. Every member is optional except `sphere`; `{"sphere": {}}` is a valid scene.'
      type: object
      required: [sphere]
      additionalProperties: false
      properties:
        sphere:
          $ref: '#/components/schemas/Sphere'
        material:
          $ref: '#/components/schemas/Material'
        lights:
          $ref: '#/components/schemas/Lights'
        camera:
          $ref: '#/components/schemas/Camera'
        model:
          $ref: '#/components/schemas/Model'
        image:
          $ref: '#/components/schemas/Image'
    Points:
      description: 1 to the server's point limit (`--max-points`, 1 000 000 by default; 422 at `/points`) of points, none equal to `sphere.center` (422 at `/points/N`).
      type: array
      minItems: 1
      items:
        $ref: '#/components/schemas/Position'
    IntensitiesRequest:
      description: A scene (the members of `Scene`, same rules) plus the points to shade.
      type: object
      required: [sphere, points]
      additionalProperties: false
      properties:
        sphere:
          $ref: '#/components/schemas/Sphere'
        material:
          $ref: '#/components/schemas/Material'
        lights:
          $ref: '#/components/schemas/Lights'
        camera:
          $ref: '#/components/schemas/Camera'
        model:
          $ref: '#/components/schemas/Model'
        image:
          $ref: '#/components/schemas/Image'
        points:
          $ref: '#/components/schemas/Points'
        terms:
          description: Also return the unclamped sums of the four terms.
          type: boolean
          default: false
    Triples:
      type: array
      items:
        type: array
        minItems: 3
        maxItems: 3
        items:
          $ref: '#/components/schemas/Finite'
    IntensitiesResponse:
      type: object
      required: [rgb]
      additionalProperties: false
      properties:
        rgb:
          description: One `[r, g, b]` per point, in order, each `min(1, max(0, I))`.
          type: array
          items:
            type: array
            minItems: 3
            maxItems: 3
            items:
              type: number
              minimum: 0
              maximum: 1
        terms:
          description: 'Only with `"terms": true`: per point, the unclamped sums over the lights (`ambient` includes the ambient lights and the lights'' ambient parts, each scaled by `att * spot` where it applies; likewise `diffuse` and `specular`).'
          type: object
          required: [emission, ambient, diffuse, specular]
          additionalProperties: false
          properties:
            emission:
              $ref: '#/components/schemas/Triples'
            ambient:
              $ref: '#/components/schemas/Triples'
            diffuse:
              $ref: '#/components/schemas/Triples'
            specular:
              $ref: '#/components/schemas/Triples'
      example:
        rgb: [[0.8, 0.8, 0.8], [0.21, 0.21, 0.21]]
