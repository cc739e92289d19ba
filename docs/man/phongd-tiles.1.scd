phongd-tiles(1)

# NAME

phongd-tiles - render one large image as tiles through phongd servers

# SYNOPSIS

*phongd-tiles* _SCENE.json_ *--url* _URL_ *-o* _OUT.png_ [*--tile* _N_] [*--parallel* _N_] [*--retries* _N_] [*--timeout* _SECONDS_] [*--quiet*]

*phongd tiles* ...

# DESCRIPTION

*phongd-tiles* renders _SCENE.json_ (its *image.region*, the whole image by
default) as square regions of *--tile* pixels, each one a *POST /v1/render*
to _URL_ with the scene's *image.region* set to the tile, *--parallel* at a
time, and stitches them into one PNG. A *phongd*(8) answer is a pure function
of the scene, so the stitched image equals the single render pixel for pixel,
and a tile can be sent to any replica behind a load balancer. A tile that
fails with a connection error, a timeout, a 5xx or 429 answer or a damaged
PNG is tried again with an exponential backoff, after the server's
*Retry-After* when it sends one; any other 4xx answer stops the run at once.

The scene is checked as the daemon would check it before any request is
sent; the pixel and light limits are the servers' to enforce.

# OPTIONS

*--url* _URL_
	The server or load balancer: *http://host:port*, */v1/render* added
	unless it is there. Required.

*-o* _FILE_, *--output* _FILE_
	The PNG to write; *-* is standard output. It is written to a
	temporary file beside _FILE_ and renamed once complete. Required.

*--tile* _N_
	The side of a tile in pixels. Default: *512*.

*--parallel* _N_
	Requests at a time. Default: *8*.

*--retries* _N_
	How often a failed tile is tried again (0 to 100). Default: *3*.

*--timeout* _SECONDS_
	The longest one request may take. Default: *300*.

*--quiet*, *-q*
	No line on standard error for a tile tried again.

*--help*, *-h*
	Print the usage and exit 0.

# EXIT STATUS

*0*
	Every tile was rendered and the image written.

*1*
	A tile still failed after its retries, or the image could not be
	written; nothing is left at _FILE_.

*2*
	A usage error, or a scene file that cannot be read or is not a valid
	scene.

# EXAMPLES

A 2048 × 2048 image as 16 tiles of 512, from a daemon on port 8089:

```
phongd --port 8089 &
until curl -sf http://127.0.0.1:8089/healthz; do sleep 0.1; done
echo '{"sphere": {}, "image": {"width": 2048, "height": 2048}}' > big.json
phongd-tiles big.json --url http://127.0.0.1:8089 --tile 512 -o big.png
kill -TERM $!; wait $!
```

# SEE ALSO

*phongd*(8), *phong*(1)
