#!/usr/bin/env bash
# One-time set-up on a fresh Debian machine: system libraries, .venv, PhysGraph.
#   bash scripts/setup.sh        the base install: what `physgraph demo` needs (~1.9 GB)
#   bash scripts/setup.sh test   plus the test extra: torch, onnxruntime, MiniLM, litellm,
#                                the sweep launchers, chromium for the viewer test (~3.8 GB)
# Idempotent: re-running only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-base}
case "$mode" in
  base) spec="." ;;
  test) spec=".[test]" ;;
  *) echo "usage: bash scripts/setup.sh [base|test]" >&2; exit 2 ;;
esac

# libusb, libgomp: open3d; GL/EGL: open3d and MuJoCo rendering;
# chromium: the viewer exporter's headless-browser test (tests/test_viewer.py)
libs=(libusb-1.0-0 libgomp1 libgl1 libegl1)
[ "$mode" = test ] && libs+=(chromium)
need_apt=()
for lib in "${libs[@]}"; do
  dpkg -s "$lib" >/dev/null 2>&1 || need_apt+=("$lib")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
# pip's chatter goes to a log, shown only when the install fails
.venv/bin/python -m pip install -q -e "$spec" > .venv/install.log 2>&1 || { cat .venv/install.log; exit 1; }
.venv/bin/python -c "import physgraph_core, open3d, mujoco" >/dev/null
