#!/bin/sh
# setpoint in a virtual environment of its own, from a fresh clone on a fresh machine.
#   sh scripts/setup.sh            .venv with setpoint (editable: edits to src/ take effect)
#   sh scripts/setup.sh test,docs  the same with extras (comma-separated, as pip spells them)
# Environment:
#   PYTHON          the interpreter that creates the environment (default: python3;
#                   Debian and Ubuntu have no `python` command)
#   SETPOINT_VENV   where the environment goes (default: .venv in the checkout)
# Why a virtual environment: Debian 12's python3 refuses `pip install` outside one
# (PEP 668, "externally-managed-environment"), and a venv keeps setpoint's
# dependencies away from the system's.  An environment that already exists is reused.
set -eu
cd "$(dirname "$0")/.."
py=${PYTHON:-python3}
venv=${SETPOINT_VENV:-.venv}
extras=${1:-}

if ! command -v "$py" >/dev/null 2>&1; then
  echo "setup: no '$py' on the PATH; install Python 3.11 or newer (Debian: apt-get install python3)" >&2
  exit 1
fi
if ! "$py" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
  echo "setup: setpoint needs Python >= 3.11; '$py' is $("$py" -c 'import sys; print(sys.version.split()[0])')" >&2
  echo "  hint: PYTHON=python3.11 sh scripts/setup.sh" >&2
  exit 1
fi

# Debian ships venv without ensurepip (the python3-venv package), so `python3 -m venv`
# fails there with a message about ensurepip; install it when we can, else say the line.
if [ ! -x "$venv/bin/python" ] && ! "$py" -c 'import ensurepip, venv' >/dev/null 2>&1; then
  pkg=$("$py" -c 'import sys; print("python3.%d-venv" % sys.version_info[1])')
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing $pkg (the venv module's pip) with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends "$pkg" >/dev/null
  else
    echo "setup: '$py -m venv' needs ensurepip, which Debian ships separately; run" >&2
    echo "  sudo apt-get install $pkg" >&2
    echo "and then this command again." >&2
    exit 1
  fi
fi

if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating the virtual environment $venv with $py"
  "$py" -m venv "$venv"
fi
spec="."
[ -n "$extras" ] && spec=".[$extras]"
echo "setup: installing setpoint${extras:+ with $extras} into $venv (the first time downloads NumPy, SciPy, SymPy, matplotlib)"
"$venv/bin/python" -m pip install -q --disable-pip-version-check -e "$spec"
echo "setup: done; run setpoint as $venv/bin/setpoint, or '. $venv/bin/activate' first"
