phong(1)

# NAME

phong - render a Phong-lit sphere, or its intensities, once

# SYNOPSIS

*phong render* _SCENE.json_ [*-o* _OUT.png_] [_OPTION_...]

*phong intensities* _SCENE.json_ [_OPTION_...]

# DESCRIPTION

*phong* answers one request of *phongd*(8) without the server: *render* is
*POST /v1/render*, *intensities* is *POST /v1/intensities*, with the same code
and the same limits, so the output is byte for byte the daemon's answer to the
same scene. _SCENE.json_ is a scene of the contract, version 1.1 (*-* reads it
from standard input). It loads neither libmicrohttpd nor GnuTLS, which makes
it quick to start for scripts and benchmarks.

*render* writes the image (PNG, or OpenEXR when the scene's *image.format* is
*"exr"*) to _OUT.png_, or to standard output without *-o* or with *-o -*.
*intensities* prints the JSON answer on standard output.

A scene that breaks the contract or a limit is not rendered: its RFC 9457
problem, with the JSON Pointer of the member at fault, is printed as one line
of JSON on standard error, and the exit status is 1.

# OPTIONS

*-o* _FILE_, *--output* _FILE_
	With *render*: where the image goes; *-* is standard output (the
	default).

*--help*, *-h*
	With *render* or *intensities*: print the options and exit 0.

The limits are *phongd*'s, from the command line or from the environment as
*PHONGD_NAME* (*phongd*(8) gives each in full):

*--max-body* _BYTES_, *PHONGD_MAX_BODY*
	The largest scene file, K/M/G suffixes; more is a 413 problem. Default:
	*8M*.

*--max-pixels* _N_|_WxH_, *PHONGD_MAX_PIXELS*
	The largest *width* × *height*. Default: *4096x4096*.

*--max-points* _N_, *PHONGD_MAX_POINTS*
	The most points of *intensities*. Default: *1000000*.

*--max-lights* _N_, *PHONGD_MAX_LIGHTS*
	The most lights. Default: *64*.

*--max-work* _N_, *PHONGD_MAX_WORK*
	The most work of the request (K/M/G suffixes). Default: *2G* (2^31).

*--deadline* _SECONDS_, *PHONGD_DEADLINE*
	Abandon the request after this long with a 503 problem. Default: none:
	*phong* sets a deadline only when one is given (*phongd*'s default is
	*30*).

*--threads* _N_, *PHONGD_THREADS*
	The render threads of a large image. Default: the number of cores.

The daemon's other options are accepted, so that one environment serves
both, and have no effect on one request; their defaults are *phongd*'s:

*--bind* _ADDR_, *PHONGD_BIND*
	The daemon's address (127.0.0.1).

*--port* _N_, *PHONGD_PORT*
	The daemon's port (8080).

*--compute-nice* _N_, *PHONGD_COMPUTE_NICE*
	How much nicer the daemon's compute threads run than its I/O thread (10).

*--drain-timeout* _SECONDS_, *PHONGD_DRAIN_TIMEOUT*
	How long the daemon's SIGTERM drain may take (30).

*--release-idle* _SECONDS_, *PHONGD_RELEASE_IDLE*
	When the daemon returns kept memory (10).

*--auth-token-file* _FILE_, *PHONGD_AUTH_TOKEN_FILE*
	The daemon's tokens (none).

*--metrics-public*, *PHONGD_METRICS_PUBLIC*
	The daemon's */metrics* without a token (off).

*--tls-cert* _FILE_, *PHONGD_TLS_CERT*
	The daemon's certificate (none).

*--tls-key* _FILE_, *PHONGD_TLS_KEY*
	The daemon's key: both or neither (none).

*--max-inflight* _N_, *PHONGD_MAX_INFLIGHT*
	The daemon's requests at once (64).

*--timeout* _SECONDS_, *PHONGD_TIMEOUT*
	The daemon's idle connection timeout (30).

*--max-connections* _N_, *PHONGD_MAX_CONNECTIONS*
	The daemon's open connections (1000).

*--cache-bytes* _BYTES_, *PHONGD_CACHE_BYTES*
	The daemon's response cache (64M).

*--max-url* _BYTES_, *PHONGD_MAX_URL*
	The daemon's longest URL (16K).

*--cors-origin* _ORIGIN_, *PHONGD_CORS_ORIGIN*
	The daemon's CORS origins (off).

*--header-timeout* _SECONDS_, *PHONGD_HEADER_TIMEOUT*
	The daemon's time for a request's headers (10).

*--min-rate* _BYTES_, *PHONGD_MIN_RATE*
	The daemon's slowest upload or download (1K).

*--min-rate-window* _SECONDS_, *PHONGD_MIN_RATE_WINDOW*
	The window the daemon measures it over (10).

*--max-body-memory* _BYTES_, *PHONGD_MAX_BODY_MEMORY*
	The daemon's request bodies in memory at once (0).

*--max-answer-memory* _BYTES_, *PHONGD_MAX_ANSWER_MEMORY*
	The daemon's answers waiting for their clients (256M).

*--auth-fail-limit* _N_, *PHONGD_AUTH_FAIL_LIMIT*
	The daemon's 401s a minute from one address (10).

*--tls-priorities* _STR_, *PHONGD_TLS_PRIORITIES*
	The daemon's GnuTLS priority string (Mozilla intermediate).

*--log-format* _text_|_json_, *PHONGD_LOG_FORMAT*
	The daemon's access-log format (text).

*--quiet*, *PHONGD_QUIET*
	The daemon's access log (off: logged).

*--version*
	Accepted and ignored.

# EXIT STATUS

*0*
	The image or the intensities were written.

*1*
	The request failed (its problem is on standard error), or the output
	could not be written.

*2*
	A usage error: no command, an unknown option, a value out of range, a
	scene file that cannot be read.

# EXAMPLES

The default sphere, 512 × 512, to a PNG:

```
echo '{"sphere": {}}' | phong render - -o sphere.png
```

The intensities at two points, with the four terms:

```
echo '{"sphere": {}, "points": [[0, 0, 1], [0.6, 0, 0.8]]}' | phong intensities -
```

A scene over a pixel limit set in the environment, answered by a 422 problem
on standard error and exit status 1:

```
echo '{"sphere": {}}' | PHONGD_MAX_PIXELS=100 phong render - -o big.png || echo "exit $?"
```

# SEE ALSO

*phongd*(8), *phongd-tiles*(1)
