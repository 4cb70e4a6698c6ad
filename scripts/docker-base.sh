#!/usr/bin/env bash
# The local base image the ConceptTree image builds on: a minimal Debian root file system made
# with debootstrap from the apt source this machine already uses, turned into an image with
# `docker import`. No registry is contacted.
#
#   scripts/docker-base.sh [--tag concepttree-base:bookworm] [--rebuild]
#
# The mirror and the suite come from apt's own configuration (`apt-get indextargets`), so the
# image gets the same packages as the host. An image already carrying the tag is reused unless
# --rebuild is given. Needs root (debootstrap), debootstrap and a running Docker engine.
set -euo pipefail

tag=concepttree-base:bookworm
rebuild=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --tag) [[ $# -ge 2 ]] || { echo "docker-base.sh: --tag needs a value" >&2; exit 2; }; tag=$2; shift 2 ;;
    --rebuild) rebuild=1; shift ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "docker-base.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

docker=${CT_DOCKER_CLI:-$(command -v /usr/bin/docker || command -v docker || true)}
[[ -n $docker ]] || { echo "docker-base.sh: no docker client (apt-get install docker.io)" >&2; exit 1; }
command -v debootstrap >/dev/null || { echo "docker-base.sh: debootstrap is not installed (apt-get install debootstrap)" >&2; exit 1; }
[[ $(id -u) -eq 0 ]] || { echo "docker-base.sh: debootstrap needs root" >&2; exit 1; }
"$docker" info >/dev/null 2>&1 || { echo "docker-base.sh: no Docker engine answers (start dockerd)" >&2; exit 1; }

if [[ $rebuild == 0 ]] && "$docker" image inspect "$tag" >/dev/null 2>&1; then
  echo "docker-base.sh: $tag exists (--rebuild to make it again)"
  exit 0
fi

# The suite this machine runs and every apt source of it (main suite, -updates, -security).
suite=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
[[ -n $suite ]] || { echo "docker-base.sh: /etc/os-release names no VERSION_CODENAME" >&2; exit 1; }
mapfile -t sources < <(apt-get indextargets --format '$(REPO_URI) $(RELEASE) $(TARGET_OF)' 'Identifier: Packages' \
  | awk -v s="$suite" '$3 == "deb" && ($2 == s || index($2, s "-") == 1) {print $1, $2}' | sort -u)
mirror=$(printf '%s\n' "${sources[@]}" | awk -v s="$suite" '$2 == s {print $1; exit}')
[[ -n $mirror ]] || { echo "docker-base.sh: apt has no source for suite '$suite' (apt-get indextargets)" >&2; exit 1; }

work=$(mktemp -d "${CT_DOCKER_WORK:-/var/tmp}/ct-base.XXXXXX")
trap 'rm -rf "$work"' EXIT
start=$SECONDS
echo "docker-base.sh: debootstrap $suite from $mirror"
debootstrap --variant=minbase "$suite" "$work/root" "$mirror" > "$work/debootstrap.log" 2>&1 \
  || { tail -20 "$work/debootstrap.log" >&2; echo "docker-base.sh: debootstrap failed" >&2; exit 1; }
: > "$work/root/etc/apt/sources.list"
for line in "${sources[@]}"; do
  read -r uri rel <<< "$line"
  echo "deb $uri $rel main" >> "$work/root/etc/apt/sources.list"
done
rm -rf "$work/root/var/lib/apt/lists/"* "$work/root/var/cache/apt/archives/"*.deb
tar -C "$work/root" --numeric-owner -c . \
  | "$docker" import --change 'CMD ["/bin/bash"]' --change 'ENV LANG=C.UTF-8' \
      -m "debootstrap $suite from $mirror" - "$tag" >/dev/null
echo "docker-base.sh: $tag made in $((SECONDS - start)) s ($("$docker" image inspect -f '{{.Size}}' "$tag" | awk '{printf "%.0f MB", $1 / 1e6}'))"
