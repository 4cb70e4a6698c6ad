# One image with every ConceptTree binary (services, sim controller, ctree).
# Build:  docker build -f docker/Dockerfile -t concepttree:dev .
# Debian bookworm packages only; nothing is downloaded at run time.
FROM debian:bookworm AS build
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake ninja-build ccache pkg-config git \
      libabsl-dev libeigen3-dev libopencv-dev nlohmann-json3-dev \
      libprotobuf-dev protobuf-compiler libgrpc++-dev protobuf-compiler-grpc \
      libsqlite3-dev libgtest-dev libgmock-dev libbenchmark-dev graphviz \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCT_BUILD_TESTS=OFF -DCT_BUILD_BENCH=OFF \
    && cmake --build build

FROM debian:bookworm-slim
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libabsl20220623 libsqlite3-0 graphviz \
      libopencv-core406 libopencv-imgproc406 libopencv-imgcodecs406 libopencv-videoio406 libopencv-dnn406 \
    && rm -rf /var/lib/apt/lists/* && useradd -r -u 10001 concepttree
COPY --from=build /src/build/bin/ /usr/local/bin/
USER concepttree
WORKDIR /data
# Services bind loopback by default; in containers pass --listen 0.0.0.0:<port> explicitly.
ENTRYPOINT ["/usr/local/bin/ctree"]
