#!/usr/bin/env bash
# System packages the tests need, from Debian's registry, installed only when missing:
# Mesa's software Vulkan/GL (the app's UI tests render headless with wgpu on lavapipe),
# Xvfb (scripts/screenshot.sh), chromium (the browser test) and the JVM microRTS runs on
# (openjdk-17-jre-headless; pgae finds it through JAVA_HOME). Needs root (or sudo).
set -euo pipefail
want=()
dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 || want+=(mesa-vulkan-drivers)
dpkg -s libgl1-mesa-dri >/dev/null 2>&1 || want+=(libgl1-mesa-dri)
command -v Xvfb >/dev/null || want+=(xvfb)
[ -x /usr/bin/chromium ] || want+=(chromium)
command -v unzip >/dev/null || want+=(unzip)
[ -f /usr/lib/jvm/java-17-openjdk-amd64/lib/server/libjvm.so ] || want+=(openjdk-17-jre-headless)
[ ${#want[@]} -eq 0 ] && exit 0
echo "installing ${want[*]} (apt)"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
$sudo apt-get update -qq >/dev/null 2>&1 || true
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${want[@]}" >/dev/null
