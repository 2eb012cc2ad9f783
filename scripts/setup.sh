#!/usr/bin/env bash
# One-time set-up on a fresh Debian machine: system libraries, .venv, PhysGraph.
# Idempotent: re-running only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
# chromium: the viewer exporter's headless-browser test (tests/test_viewer.py)
for lib in libusb-1.0-0 libgomp1 libgl1 libegl1 chromium; do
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
.venv/bin/python -m pip install -q -e ".[test]" > .venv/install.log 2>&1 || { cat .venv/install.log; exit 1; }
.venv/bin/python -c "import physgraph_core, open3d, mujoco" >/dev/null
