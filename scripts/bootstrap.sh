#!/usr/bin/env bash
# Creates the virtual environment and installs the project with the given extras (default: all that
# run here). Installs the one system library open3d needs (libusb-1.0) when it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
EXTRAS=${EXTRAS:-simulator,grounder,reconstructor,planner,reasoner,segmenter,eval,gateway,client,rerun,dev}
PYTHON=${PYTHON:-python3}

if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  if command -v apt-get >/dev/null; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    echo "installing libusb-1.0-0 (needed by open3d)"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null \
      || { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0; }
  else
    echo "warning: libusb-1.0 not found and no apt-get; install it with your package manager" >&2
  fi
fi

[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -c constraints.txt -e ".[${EXTRAS}]"
touch "$VENV/.installed"
