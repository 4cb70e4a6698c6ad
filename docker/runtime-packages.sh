#!/bin/sh
# Prints the Debian packages that own the shared libraries the given binaries load: the image's
# runtime stage installs exactly these (plus graphviz for tree rendering), no -dev packages.
set -eu
for bin in "$@"; do ldd "$bin"; done | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | sort -u | while read -r lib; do
  real=$(readlink -f "$lib")
  # usr-merged systems: a library may be recorded under /lib or /usr/lib
  dpkg -S "$real" 2>/dev/null || dpkg -S "${real#/usr}" 2>/dev/null || dpkg -S "/usr$real" 2>/dev/null \
    || { echo "runtime-packages.sh: no package owns $real" >&2; exit 1; }
done | cut -d: -f1 | sort -u
