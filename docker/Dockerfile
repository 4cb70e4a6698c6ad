# One image with every ConceptTree binary: the seven services, the simulated controller, the
# console and ctree. Built on the local base image of scripts/docker-base.sh (debootstrap of
# Debian bookworm, no registry):
#
#   scripts/docker-base.sh
#   DOCKER_BUILDKIT=1 docker build --network host -f docker/Dockerfile -t concepttree:dev .
#
# (scripts/compose-test.sh does both.) The build stage installs what scripts/setup.sh --build
# lists and keeps its compiler cache in a BuildKit cache mount, so a rebuild after a change
# compiles only what changed. The runtime stage holds the binaries and exactly the Debian
# packages that own the libraries they load. Nothing is downloaded at run time.
ARG BASE=concepttree-base:bookworm

FROM ${BASE} AS build
COPY scripts/setup.sh /src/scripts/setup.sh
RUN /src/scripts/setup.sh --build && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
ENV CCACHE_DIR=/ccache
RUN --mount=type=cache,target=/ccache \
    cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCT_BUILD_TESTS=OFF -DCT_BUILD_BENCH=OFF \
          -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null \
 && cmake --build build --target ctree store_service concept_service policy_service ingest_service \
          trainer_service gateway_service labeler_service console_service sim_controller \
 && mkdir /out && cp build/bin/* /out/ && strip /out/* \
 && docker/runtime-packages.sh /out/* > /out-packages.txt && cat /out-packages.txt

FROM ${BASE} AS runtime
COPY --from=build /out-packages.txt /tmp/runtime-packages.txt
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends graphviz $(cat /tmp/runtime-packages.txt) \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin concepttree \
 && mkdir -p /data && chown concepttree:concepttree /data
COPY --from=build /out/ /usr/local/bin/
COPY docker/healthcheck.sh /usr/local/bin/ct-healthcheck
USER concepttree
WORKDIR /data
VOLUME /data
# Services bind loopback unless told otherwise: in a container pass --listen 0.0.0.0:<port>.
# The health check asks the gRPC health service at CT_HEALTH_ADDR (docker/healthcheck.sh).
HEALTHCHECK --interval=5s --timeout=4s --start-period=20s --retries=3 CMD ["ct-healthcheck"]
ENTRYPOINT ["ctree"]
CMD ["--help"]
