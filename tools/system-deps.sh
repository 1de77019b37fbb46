#!/bin/sh
# The one system dependency pip cannot bring: EGL/Mesa, for headless MuJoCo rendering (GIFs,
# MP4s, `curious-bench render`). Nothing to do when libEGL is already there; otherwise install
# the Debian/Ubuntu packages with apt-get (as root, or through sudo). Where it cannot, it says so
# in one line and exits 0: only rendering needs EGL, and `curious-bench render` says so too.
set -u
PACKAGES="libegl1 libopengl0 libegl-mesa0 libgl1-mesa-dri"
SKIP="system-deps: EGL not installed, rendering will not work (training and tests do not need it)"
if ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' && ldconfig -p | grep -q 'libOpenGL.so.0'; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "$SKIP: no apt-get here; install EGL and Mesa (Debian names: $PACKAGES)" >&2
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo"; else
    echo "$SKIP: not root and no sudo; as root: apt-get install $PACKAGES" >&2
    exit 0
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq >/dev/null 2>&1 || true
if ! $SUDO apt-get install -y -qq $PACKAGES >/dev/null 2>&1; then
  echo "$SKIP: apt-get install $PACKAGES failed" >&2
fi
exit 0
