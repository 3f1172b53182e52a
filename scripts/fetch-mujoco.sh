#!/usr/bin/env bash
# Installs the MuJoCo 3.17.0 shared library and C headers into vendor/mujoco (git-ignored)
# from the PyPI wheel `mujoco==3.17.0` (Linux x86-64), checked by sha256:
#   vendor/mujoco/lib/libmujoco.so.3.17.0, lib/libmujoco.so -> libmujoco.so.3.17.0,
#   vendor/mujoco/include/mujoco/*.h, vendor/mujoco/licenses/.
# Idempotent: does nothing when the library is already there. Needs python3 with pip and unzip.
# (Debian's libmujoco is 2.2: too old for mujoco-rs 7, which asserts 3.17.0.)
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=3.17.0
WHEEL=mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
SHA256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
DEST=vendor/mujoco
if [ -f "$DEST/lib/libmujoco.so.$VERSION" ] && [ -L "$DEST/lib/libmujoco.so" ]; then
  echo "MuJoCo $VERSION already in $DEST"
  exit 0
fi
if [ "$(uname -s)-$(uname -m)" != "Linux-x86_64" ]; then
  echo "fetch-mujoco.sh: only Linux x86-64 is supported (got $(uname -s)-$(uname -m))" >&2
  exit 1
fi
command -v python3 >/dev/null || { echo "fetch-mujoco.sh: python3 with pip is needed (apt-get install python3-pip)" >&2; exit 1; }
command -v unzip >/dev/null || { echo "fetch-mujoco.sh: unzip is needed (apt-get install unzip)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m pip download --quiet --no-deps --only-binary=:all: \
  --python-version 3.11 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
  "mujoco==$VERSION" -d "$tmp"
[ -f "$tmp/$WHEEL" ] || { echo "fetch-mujoco.sh: pip did not fetch $WHEEL (got: $(ls "$tmp"))" >&2; exit 1; }
echo "$SHA256  $tmp/$WHEEL" | sha256sum --check --quiet
unzip -q "$tmp/$WHEEL" "mujoco/libmujoco.so.$VERSION" "mujoco/include/*" "mujoco-$VERSION.dist-info/licenses/*" -d "$tmp/x"
rm -rf "$DEST"
mkdir -p "$DEST/lib" "$DEST/licenses"
mv "$tmp/x/mujoco/libmujoco.so.$VERSION" "$DEST/lib/"
ln -s "libmujoco.so.$VERSION" "$DEST/lib/libmujoco.so"
mv "$tmp/x/mujoco/include" "$DEST/include"
mv "$tmp/x/mujoco-$VERSION.dist-info/licenses/"* "$DEST/licenses/"
echo "MuJoCo $VERSION installed in $DEST (library: $DEST/lib, headers: $DEST/include)"
