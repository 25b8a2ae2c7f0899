#!/usr/bin/env bash
# Installs what Folio needs on a fresh Debian 12 machine, idempotently: the Debian packages
# for building against OpenCV (and Python's OpenCV for the comparison script), Mesa's Vulkan
# software rasteriser (lavapipe) for the projector's renderer where there is no GPU, the X
# libraries its window needs with Xvfb and xwd for the window test, and a Rust toolchain check. Quick once done: it only asks apt when a package is missing.
set -euo pipefail

packages=(pkg-config libopencv-dev libopencv-contrib-dev clang libclang-dev python3-opencv python3-numpy
    mesa-vulkan-drivers libvulkan1
    xvfb xauth x11-apps libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0)

missing=()
for package in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$package")
    fi
done

if ((${#missing[@]})); then
    echo "setup: installing Debian packages: ${missing[*]}"
    sudo_cmd=()
    if [[ $(id -u) -ne 0 ]]; then
        command -v sudo >/dev/null || { echo "setup: not root and no sudo; install as root: apt-get install ${missing[*]}" >&2; exit 1; }
        sudo_cmd=(sudo)
    fi
    "${sudo_cmd[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    echo "setup: Debian packages installed"
else
    echo "setup: Debian packages present"
fi

command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }
echo "setup: $(cargo --version)"
