#!/usr/bin/env bash
# Installs what stovsg needs on a fresh Debian/Ubuntu machine, and nothing twice:
# - a software graphics adapter: OpenGL through EGL on Mesa llvmpipe (libegl1 libegl-mesa0
#   libgl1-mesa-dri) and Vulkan on Mesa lavapipe (libvulkan1 mesa-vulkan-drivers). wgpu picks Vulkan
#   when present; on a machine with a GPU its own driver is used instead;
# - Python 3 with venv (the model converter and the xArm SDK check run in the local .venv);
# - a sans-serif font (fonts-dejavu-core) for the labels of the PNG plots.
# The Rust toolchain is expected to be installed already (rustup).
set -euo pipefail

need=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri libvulkan1 mesa-vulkan-drivers fonts-dejavu-core; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
# Python 3 with venv and pip, for the local .venv of the model converter and the xArm SDK check.
command -v python3 >/dev/null || need+=(python3)
python3 -c "import venv, ensurepip" 2>/dev/null || need+=(python3-venv)

if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ] && ! command -v sudo >/dev/null; then
    echo "setup: missing packages ${need[*]}; install them as root: apt-get install ${need[*]}" >&2
    exit 1
  fi
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "setup: installing ${need[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get install -y -q "${need[@]}" >/dev/null \
    || { $SUDO apt-get update -q >/dev/null && $SUDO apt-get install -y -q "${need[@]}" >/dev/null; }
fi

command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust with rustup" >&2; exit 1; }
