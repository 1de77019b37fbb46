#!/bin/sh
# The one system dependency pip cannot bring: EGL/Mesa, for headless MuJoCo rendering (GIFs,
# MP4s, `curious-bench render`). Nothing to do when libEGL is already there; otherwise install
# the Debian/Ubuntu packages with apt-get (as root, or through sudo).
set -eu
PACKAGES="libegl1 libopengl0 libegl-mesa0 libgl1-mesa-dri"
if ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' && ldconfig -p | grep -q 'libOpenGL.so.0'; then
  exit 0
fi
if ! command -v apt-get >/dev/null; then
  echo "system-deps: no apt-get; install EGL and Mesa (Debian names: $PACKAGES) for rendering" >&2
  exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null; then SUDO="sudo"; else
    echo "system-deps: run as root or install: apt-get install $PACKAGES" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq || true
$SUDO apt-get install -y -qq $PACKAGES >/dev/null
