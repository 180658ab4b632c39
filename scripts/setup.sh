#!/usr/bin/env bash
# Set up usv-mj on a fresh Debian/Ubuntu machine: the offscreen GL libraries (Mesa EGL, OSMesa
# fallback), a virtual environment in .venv and the package with its pinned dependencies.
#   bash scripts/setup.sh          # runtime only
#   bash scripts/setup.sh --test   # plus the test tools and the optional Ray, RL (PettingZoo) and live (Foxglove) extras (their tests run too)
set -euo pipefail
cd "$(dirname "$0")/.."

GL_PACKAGES=(libegl1 libopengl0 libegl-mesa0 libgl1-mesa-dri libosmesa6)
[ "${1:-}" = "--test" ] && GL_PACKAGES+=(xvfb xauth)  # tests/test_view.py: the viewer under a virtual display
missing=()
for pkg in "${GL_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    echo "setup: installing offscreen GL libraries: ${missing[*]}"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "setup: warning: cannot install ${missing[*]} (no apt-get); video rendering may be unavailable" >&2
  fi
fi

PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
extra=""
[ "${1:-}" = "--test" ] && extra="[test,ray,rl,live]"
.venv/bin/python -m pip install -q -e ".${extra}"
echo "setup: ready ($(.venv/bin/python -c 'import mujoco, dm_control, usv_mj; print("mujoco", mujoco.__version__)'))"
