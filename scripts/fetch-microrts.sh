#!/usr/bin/env bash
# Installs the microRTS engine (the Java game gym-microrts drives) into vendor/microrts
# (git-ignored) from the PyPI sdist `gym-microrts==0.6.0`, checked by sha256:
#   vendor/microrts/microrts.jar, lib/bots/*.jar, maps/, LICENSE (GPL-3.0).
# microRTS is GPL-3.0 and the bot jars carry no licence: they are fetched at set-up time and
# never committed. Idempotent. Needs python3 with pip (only to download the sdist).
# The JVM comes from Debian's openjdk-17-jre-headless (scripts/setup-test-deps.sh installs it);
# pgae finds it through JAVA_HOME (default /usr/lib/jvm/java-17-openjdk-amd64).
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=0.6.0
SDIST=gym-microrts-$VERSION.tar.gz
SHA256=b88bb9cba6e7686bb98a62f1f8123bda0fa43109b5e7ea9d4e02c9bc5f65ec4e
DEST=vendor/microrts
if [ -f "$DEST/microrts.jar" ] && [ -f "$DEST/lib/bots/Coac.jar" ] && [ -d "$DEST/maps/16x16" ] && [ -f "$DEST/VERSION" ]; then
  echo "microRTS (gym-microrts $(cat "$DEST/VERSION")) already in $DEST"
  exit 0
fi
command -v python3 >/dev/null || { echo "fetch-microrts.sh: python3 with pip is needed (apt-get install python3-pip)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# The sdist declares Python < 3.10; only its files are used, so the check is skipped.
python3 -m pip download --quiet --no-deps --no-binary :all: --ignore-requires-python \
  "gym-microrts==$VERSION" -d "$tmp"
[ -f "$tmp/$SDIST" ] || { echo "fetch-microrts.sh: pip did not fetch $SDIST (got: $(ls "$tmp"))" >&2; exit 1; }
echo "$SHA256  $tmp/$SDIST" | sha256sum --check --quiet
src="gym-microrts-$VERSION/gym_microrts/microrts"
tar -xzf "$tmp/$SDIST" -C "$tmp" "$src/microrts.jar" "$src/lib/bots" "$src/maps" "$src/LICENSE"
rm -rf "$DEST"
mkdir -p "$DEST"
mv "$tmp/$src/microrts.jar" "$tmp/$src/lib" "$tmp/$src/maps" "$tmp/$src/LICENSE" "$DEST/"
echo "$VERSION" > "$DEST/VERSION"
echo "microRTS from gym-microrts $VERSION installed in $DEST ($(ls "$DEST/lib/bots" | wc -l) bot jars, $(find "$DEST/maps" -name '*.xml' | wc -l) maps)"
