#!/bin/sh
# Tools the report checks need (Debian packages), installed only when missing,
# then the report tests with CI=true so a missing tool fails instead of skipping.
#   .ci/report-checks.sh            install what is missing, run tests/test_report_*.py
#   .ci/report-checks.sh --install  install only
set -eu
cd "$(dirname "$0")/.."

need=""
command -v octave >/dev/null 2>&1 || need="$need octave"
if command -v octave >/dev/null 2>&1; then
  octave --no-gui --quiet --eval "pkg load control" >/dev/null 2>&1 || need="$need octave-control"
else
  need="$need octave-control"
fi
command -v pdflatex >/dev/null 2>&1 || need="$need texlive-latex-base texlive-latex-recommended texlive-fonts-recommended"
command -v pdftoppm >/dev/null 2>&1 || need="$need poppler-utils"
command -v chromium >/dev/null 2>&1 || need="$need chromium"

if [ -n "$need" ]; then
  echo "report-checks: installing$need"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  # shellcheck disable=SC2086
  apt-get install -y -qq --no-install-recommends $need >/dev/null
fi

[ "${1:-}" = "--install" ] && exit 0
# the interpreter of scripts/setup.sh's environment when there is one, else $PYTHON or python3
py=${PYTHON:-python3}
[ -x "${SETPOINT_VENV:-.venv}/bin/python" ] && py="${SETPOINT_VENV:-.venv}/bin/python"
CI=true PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}" "$py" -m pytest -q tests/test_report_*.py
