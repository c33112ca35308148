#!/usr/bin/env bash
# Everything forehand needs on a fresh Debian/Ubuntu machine, then the package itself.
#   ./install.sh          the package with the forecaster and the simulator
#   ./install.sh --test   the same plus the test tools and peer solvers
#   ./install.sh --docs   the docs site's tools only (MkDocs, material, mkdocstrings: .[docs])
set -euo pipefail
cd "$(dirname "$0")"

if [ "${1:-}" = "--docs" ]; then
    # The site is read from the sources (mkdocstrings parses them, imports nothing): no EGL,
    # no models, no kernels to compile.
    python -m pip install -e ".[docs]"
    echo "docs tools installed. The site (mkdocs.yml, pages in docs/):"
    echo "  mkdocs serve             serves it at http://127.0.0.1:8000"
    echo "  mkdocs build --strict    builds it into $(pwd)/site/"
    exit 0
fi

# Headless MuJoCo rendering on the CPU goes through EGL and Mesa's software rasteriser.
egl_packages="libegl1 libegl-mesa0 libgl1-mesa-dri"
if command -v apt-get >/dev/null 2>&1 && command -v dpkg-query >/dev/null 2>&1; then
    missing=""
    for package in $egl_packages; do
        dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "ok installed" \
            || missing="$missing $package"
    done
    if [ -n "$missing" ]; then
        sudo=""
        [ "$(id -u)" -ne 0 ] && sudo="sudo"
        echo "installing Debian packages:$missing"
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq $missing
    fi
else
    echo "note: not a Debian system; install EGL + Mesa for offscreen rendering ($egl_packages)" >&2
fi

extras="forecast,sim,cell,robot"
[ "${1:-}" = "--test" ] && extras="test"
python -m pip install -e ".[$extras]"

# MediaPipe's hand models (Apache-2.0) are taken out of the mediapipe 0.10.21 wheel from PyPI
# (mediapipe itself is not installed: it pins numpy < 2); nothing downloads at run time.
if ! forehand models install; then
    echo "warning: the hand models could not be installed; forehand run needs them:" \
         "run forehand models install when PyPI is reachable" >&2
fi

# numba compiles the sequencer's and the planners' kernels the first time they run (about a
# minute on 2 cores); compile and cache them now so that no command does it at first use.
if ! forehand warmup; then
    echo "warning: forehand warmup failed (above); commands compile their kernels on first use" >&2
fi
