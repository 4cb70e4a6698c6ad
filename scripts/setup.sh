#!/usr/bin/env bash
# Installs the Debian packages the build, the tests and the demo need.
#
#   scripts/setup.sh            everything the build, the tests and the demo need (the default)
#   scripts/setup.sh --build    only what building the product needs (the Docker image's build stage)
#   scripts/setup.sh --docker   the Docker engine, debootstrap and docker-compose (scripts/compose-test.sh)
#
# Non-interactive and idempotent: packages already present are not touched, and
# `apt-get update` runs only when something is missing and the lists are stale.
# Works as root or through sudo. Nothing is fetched from anywhere but Debian.
set -euo pipefail

BUILD_PACKAGES=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git
  # core libraries
  libabsl-dev libeigen3-dev libopencv-dev nlohmann-json3-dev
  libprotobuf-dev protobuf-compiler
  # services
  libgrpc++-dev protobuf-compiler-grpc libsqlite3-dev sqlite3
  # development certificates for mutual TLS (scripts/make_certs.sh; auth tests)
  openssl
  # HTTP(S) client and server for the OpenAI-compatible VLM endpoints (labeler, simulated VLM)
  libcpp-httplib-dev
  # rendering decision trees to SVG/PNG (optional at run time)
  graphviz
)
TEST_PACKAGES=(
  # tests and benchmarks
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  # independent references used by the tests (run with /usr/bin/python3)
  python3 python3-numpy python3-sklearn python3-onnx
  # ResNet-18 exported with torch and checked against it (tests/encoder/resnet18_torch_test.cc)
  python3-torch python3-torchvision
  # the operator console's browser test (tests/console: headless chromium through chromedriver)
  chromium chromium-driver
  # the Python client (clients/python: gRPC stubs from Debian's protoc plugin, its tests)
  python3-grpcio python3-protobuf python3-pytest
  # the Kubernetes manifests' check (tests/deploy)
  python3-yaml
)
# The image and the compose stack (scripts/docker-base.sh, scripts/compose-test.sh).
DOCKER_PACKAGES=(docker.io debootstrap docker-compose)

case ${1:-} in
  "") PACKAGES=("${BUILD_PACKAGES[@]}" "${TEST_PACKAGES[@]}")
      # the Kubernetes manifests' check (tests/deploy): any kubectl with kustomize will do
      command -v kubectl >/dev/null 2>&1 || PACKAGES+=(kubernetes-client) ;;
  --build) PACKAGES=("${BUILD_PACKAGES[@]}") ;;
  --docker) PACKAGES=("${DOCKER_PACKAGES[@]}") ;;
  *) echo "setup.sh: unknown argument '$1' (none, --build or --docker)" >&2; exit 2 ;;
esac

if [[ $(id -u) -eq 0 ]]; then
  SUDO=()
elif command -v sudo >/dev/null 2>&1; then
  SUDO=(sudo)
else
  echo "setup.sh: need root or sudo to install packages" >&2
  exit 1
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "setup.sh: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "setup.sh: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
# Update the package lists only when they are older than a day or absent.
lists=/var/lib/apt/lists
if [[ -z $(find "$lists" -maxdepth 1 -name '*Packages*' -mmin -1440 2>/dev/null | head -1) ]]; then
  "${SUDO[@]}" apt-get update -q
fi
if ! "${SUDO[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"; then
  # A stale list can name versions the mirror no longer has: refresh once and retry.
  "${SUDO[@]}" apt-get update -q
  "${SUDO[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
