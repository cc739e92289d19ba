phongd(8)

# NAME

phongd - the Phong-lighting HTTP service

# SYNOPSIS

*phongd* [_OPTION_...]

*phongd render* _SCENE.json_ [*-o* _OUT.png_] [_OPTION_...]

*phongd intensities* _SCENE.json_ [_OPTION_...]

*phongd tiles* _SCENE.json_ *--url* _URL_ *-o* _OUT.png_ [_OPTION_...]

# DESCRIPTION

*phongd* lights one sphere with OpenGL's fixed-function Phong (or
Blinn-Phong) model and answers over HTTP: a scene as JSON in, a PNG or
OpenEXR image, or the intensities at given points as JSON, out. What it
computes, and how precisely, is the scene contract, version 1.1, whose
OpenAPI document the daemon serves itself (*GET /v1/openapi.yaml*).

Without a command *phongd* serves HTTP until SIGTERM. *render* and
*intensities* answer one request the same way without a server, as
*phong*(1) does; *tiles* runs *phongd-tiles*(1).

Every answer that is not a success is an RFC 9457 problem
(*application/problem+json*) whose *pointer* names the member of the scene at
fault. Every request is logged on standard error, one line each, unless
*--quiet*; under systemd the lines go to the journal.

# OPTIONS

Each option can also be set in the environment as *PHONGD_NAME*: the
option's name in upper case, *-* written as *\_* (*--max-body 1M* or
*PHONGD_MAX_BODY=1M*). The command line wins over the environment. Sizes
take the binary suffixes K, M and G (*8M* is 8 MiB). The packaged service
reads these assignments from _/etc/phongd/phongd.conf_.

*--bind* _ADDR_, *PHONGD_BIND*
	The IPv4 or IPv6 address to listen on. Default: *127.0.0.1*.

*--port* _N_, *PHONGD_PORT*
	The TCP port; *0* picks a free one, printed in the line "phongd VERSION
	listening on http://ADDR:PORT" on standard output. Default: *8080*.

*--threads* _N_, *PHONGD_THREADS*
	Compute threads (renders and intensities), and the render threads one
	image may use (1 to 1024); one more thread does all the network I/O and
	answers the probes. Default: the number of cores.

*--compute-nice* _N_, *PHONGD_COMPUTE_NICE*
	The compute threads raise their nice value by _N_ (0 to 19) over the
	I/O thread's, so that when every core renders the I/O thread still gets
	the CPU as soon as a socket is ready and probes are answered at once.
	Raising a nice value needs no privilege. 0 runs them at the I/O
	thread's priority. Default: *10*.

*--max-body* _BYTES_, *PHONGD_MAX_BODY*
	The largest request body; more is 413, refused as soon as it is known.
	Default: *8M*.

*--max-pixels* _N_|_WxH_, *PHONGD_MAX_PIXELS*
	The largest *width* × *height* of an image; more is 422. Default:
	*4096x4096*.

*--max-points* _N_, *PHONGD_MAX_POINTS*
	The most points of one */v1/intensities* request; more is 422.
	Default: *1000000*.

*--max-lights* _N_, *PHONGD_MAX_LIGHTS*
	The most lights of one scene; more is 422. Default: *64*.

*--max-work* _N_, *PHONGD_MAX_WORK*
	The most work of one request, K, M and G suffixes: *width* × *height*
	× *samples*² × (1 + _m_) of a render's region, *points* × (1 + _m_) of
	intensities, _m_ the lights that are not ambient; more is 422.
	Default: *2G* (2^31).

*--deadline* _SECONDS_, *PHONGD_DEADLINE*
	A render or intensities request still worked on after this long is
	abandoned with 503 and *Retry-After*; *0* sets no deadline. Default:
	*30*.

*--drain-timeout* _SECONDS_, *PHONGD_DRAIN_TIMEOUT*
	On SIGTERM or SIGINT the requests in flight and queued are finished for
	at most this long; what is left then is cut: its work stops, its
	connection closes unanswered and the log says how many. *0* waits as
	long as they take. Default: *30*.

*--release-idle* _SECONDS_, *PHONGD_RELEASE_IDLE*
	The memory freed by a request is kept for the next one; after this long
	with no request being worked on it goes back to the kernel. *0* keeps
	it. Default: *10*.

*--auth-token-file* _FILE_, *PHONGD_AUTH_TOKEN_FILE*
	Require *Authorization: Bearer* _TOKEN_ with one of the tokens of
	_FILE_, one a line, *#* starting a comment; else 401. The file is read
	again on SIGHUP. */healthz* and */readyz* stay open. A token has 32 to
	256 visible ASCII characters; a shorter one, a longer line or a NUL byte
	refuses the file (exit status 2 at start-up; on SIGHUP the old tokens
	stay). With tokens, answers say *Cache-Control: private* and *Vary:
	Authorization*. Default: none (no token needed).

*--metrics-public*, *PHONGD_METRICS_PUBLIC*
	*/metrics* needs no token even with *--auth-token-file*. Default: off.

*--tls-cert* _FILE_, *PHONGD_TLS_CERT*
	Serve HTTPS with this PEM certificate (or chain); needs *--tls-key*.
	Default: none (plain HTTP).

*--tls-key* _FILE_, *PHONGD_TLS_KEY*
	The certificate's PEM private key: both or neither of *--tls-cert* and
	*--tls-key*. A missing or bad pair, or a key file its group or others
	may read (chmod 600 it), is one line at start-up and exit status 2.
	Default: none.

*--tls-priorities* _STR_, *PHONGD_TLS_PRIORITIES*
	The GnuTLS priority string of HTTPS. The default is TLS 1.2 and 1.3
	with forward-secret AEAD suites only (Mozilla intermediate); one GnuTLS
	cannot parse is exit status 2.

*--max-inflight* _N_, *PHONGD_MAX_INFLIGHT*
	Requests worked on at once; more get 503 with *Retry-After*. Default:
	*64*.

*--timeout* _SECONDS_, *PHONGD_TIMEOUT*
	Idle connections are closed after this long. Default: *30*.

*--max-connections* _N_, *PHONGD_MAX_CONNECTIONS*
	Open connections; more get a fast 503. Default: *1000*.

*--cache-bytes* _BYTES_, *PHONGD_CACHE_BYTES*
	The size of the response cache for renders and intensities; *0* turns
	it off. Default: *64M*.

*--max-url* _BYTES_, *PHONGD_MAX_URL*
	The longest URL (path and query) of a request; more is 414. Default:
	*16K*.

*--cors-origin* _ORIGIN_, *PHONGD_CORS_ORIGIN*
	Let pages of this origin (*https://host[:port]*, or *\** for any) call
	the API from a browser; repeatable, or a comma-separated list in the
	environment. Default: off (no CORS header is sent).

*--header-timeout* _SECONDS_, *PHONGD_HEADER_TIMEOUT*
	A request line and headers not all in this long after the connection's
	start (or the previous answer on it) get 408 and the connection is
	closed; trickling bytes do not restart the clock. *0* = none. Default:
	*10*.

*--min-rate* _BYTES_, *PHONGD_MIN_RATE*
	An upload or a download moving fewer bytes a second than this over a
	window of *--min-rate-window* is closed, and counted in
	*phongd_slow_clients_total*. *0* = none. Default: *1K*.

*--min-rate-window* _SECONDS_, *PHONGD_MIN_RATE_WINDOW*
	The window *--min-rate* is measured over (1 to 3600). Default: *10*.

*--max-body-memory* _BYTES_, *PHONGD_MAX_BODY_MEMORY*
	Request bodies held in memory at once (arriving, queued, worked on); a
	body that does not fit gets 503. *0* = *--max-inflight* times
	*--max-body*. Default: *0*.

*--max-answer-memory* _BYTES_, *PHONGD_MAX_ANSWER_MEMORY*
	Answers made and still being sent to their clients, held at once (a
	large intensities answer is streamed: it counts its points and the few
	blocks it queues, not the answer); past it, new renders and
	intensities get 503. *0* = no bound. Default: *256M*.

*--auth-fail-limit* _N_, *PHONGD_AUTH_FAIL_LIMIT*
	After _N_ 401s in a minute from one client address, its requests get
	429 with *Retry-After* for the rest of that minute, whatever token they
	carry; counted in *phongd_auth_throttled_total*. Behind a proxy every
	client has the proxy's address. *0* = no limit. Default: *10*.

*--log-format* _text_|_json_, *PHONGD_LOG_FORMAT*
	The access log's lines: text, or one JSON object a line (time, client,
	method, path, status, bytes, ms). Control bytes and bytes that are not
	UTF-8 are escaped either way. Default: *text*.

*--quiet*, *PHONGD_QUIET*
	No access-log line per request on standard error. Default: off.

*-o* _FILE_, *--output* _FILE_
	With *render*: the file to write the image to, *-* for standard output
	(the default).

*--help*, *-h*
	Print the options and exit 0.

*--version*
	Print "phongd VERSION" and exit 0.

# ENDPOINTS

*POST /v1/render*, *GET /v1/render?scene=*_BASE64URL_
	The scene as JSON (*Content-Type: application/json*), or as the
	base64url of the same JSON in the query; the answer is a PNG
	(*image/png*) or, with *"format": "exr"*, an OpenEXR file
	(*image/x-exr*), with a strong *ETag* (304 to *If-None-Match*).

*POST /v1/intensities*, *GET /v1/intensities?scene=*_BASE64URL_
	The intensities at the scene's *points*, as JSON: one clamped RGB
	triple a point, and the four terms. Every number is the exact value
	of the contract's formulas rounded once to the nearest double, the
	same on every machine.

*GET /healthz*
	200 "ok" while the process runs.

*GET /readyz*
	200 "ready" while it takes work, 503 once it drains.

*GET /metrics*
	Prometheus text: requests by endpoint and status, durations, pixels.

*GET /v1/openapi.yaml*
	The OpenAPI document of this API.

*GET /*
	The playground, a page to edit a scene and watch it render.

# SIGNALS

*SIGTERM*, *SIGINT*
	Drain: */readyz* answers 503, keep-alive connections close after their
	current answer, the connections already queued are still taken, then
	no new one; the requests in flight finish (for at most 30 seconds) and
	the daemon exits 0. Under systemd it reports STOPPING=1 first.

*SIGHUP*
	Read the *--auth-token-file* again. A file that cannot be read or is
	not valid keeps the old tokens and is logged; the tokens themselves are
	never logged. *systemctl reload phongd* sends it.

*SIGPIPE*
	Ignored.

# ENVIRONMENT

*PHONGD_NAME*
	Each option, as above.

*NOTIFY_SOCKET*
	Set by systemd for a *Type=notify* unit: the daemon sends READY=1 once
	it serves, RELOADING=1 and READY=1 around a SIGHUP, and STOPPING=1 on
	SIGTERM (the *sd_notify*(3) protocol).

# FILES

_/etc/phongd/phongd.conf_
	The packaged service's settings: every option as a commented
	*PHONGD_NAME=VALUE* line, read by the unit's *EnvironmentFile=*. A
	configuration file of the package: an upgrade keeps your changes.

_/etc/phongd/tokens_
	The access tokens, one a line, when *PHONGD_AUTH_TOKEN_FILE* names it:
	mode 0640, owner root, group phongd, so that the service can read it and
	other users cannot.

_/lib/systemd/system/phongd.service_
	The systemd unit: a sandboxed service under the system user *phongd*.
	Change it with *systemctl edit phongd*.

# EXIT STATUS

*0*
	Stopped by SIGTERM or SIGINT after draining; *--help*, *--version*; a
	*render* or *intensities* command that succeeded.

*1*
	The address could not be bound (in use, not local); a *render* or
	*intensities* request that failed: its problem is printed as one line
	of JSON on standard error.

*2*
	A usage or configuration error: an unknown option, a value out of range,
	a token, certificate or key file that cannot be read or is not valid, a
	scene file that cannot be read.

# EXAMPLES

Serve on a port of its own, render the default sphere once it answers, and
stop the daemon:

```
phongd --port 8089 &
until curl -sf http://127.0.0.1:8089/healthz; do sleep 0.1; done
curl -s -H 'Content-Type: application/json' --data '{"sphere": {}}' \\
     http://127.0.0.1:8089/v1/render -o sphere.png
kill -TERM $!; wait $!
```

One render without a server, with a smaller pixel limit from the
environment:

```
echo '{"sphere": {}}' | PHONGD_MAX_PIXELS=1024x1024 phongd render - -o sphere.png
```

The packaged service: to serve on every interface and ask for tokens, set
*PHONGD_BIND=0.0.0.0* and *PHONGD_AUTH_TOKEN_FILE=/etc/phongd/tokens* in
_/etc/phongd/phongd.conf_, put the tokens in _/etc/phongd/tokens_, then:

```
systemctl restart phongd
systemctl reload phongd      # after each change of /etc/phongd/tokens
journalctl -u phongd         # the access log
```

# SEE ALSO

*phong*(1), *phongd-tiles*(1), *systemd.exec*(5), *sd_notify*(3)

The scene contract and the API document: _/usr/share/doc/phongd/_.
