# phongd in a container: build with the `build` packages of deps.txt and the
# same `make` as a developer's machine, run with only the `runtime` packages.
#
#   docker build -t phongd .
#   docker run --rm -p 8080:8080 phongd
#
# deps.txt is the one package list (the Makefile's `make deps` reads it too);
# tests/api/dockerfile.sh holds this file to it, since no Docker engine runs
# in CI.

FROM debian:bookworm-slim AS build
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
COPY deps.txt ./
RUN apt-get update \
 && awk '$1=="build"{print $2}' deps.txt | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/*
COPY . .
# DEPS_STAGES=build: the packages are in place; `make` checks them (installing
# nothing) and builds build/phongd, build/phong and build/phongd-tiles exactly
# as `make` does outside.
RUN make DEPS_STAGES=build WERROR=1 \
 && ./build/phongd --version

FROM debian:bookworm-slim
ENV DEBIAN_FRONTEND=noninteractive
COPY deps.txt /tmp/deps.txt
RUN apt-get update \
 && awk '$1=="runtime"{print $2}' /tmp/deps.txt | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/deps.txt \
 && useradd --system --user-group --no-create-home --shell /usr/sbin/nologin phongd
COPY --from=build /src/build/phongd /src/build/phong /src/build/phongd-tiles /usr/local/bin/
USER phongd
# Any invocation listens on every interface inside the container.
ENV PHONGD_BIND=0.0.0.0
EXPOSE 8080
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/usr/local/bin/phongd"]
CMD ["--bind", "0.0.0.0", "--port", "8080"]
