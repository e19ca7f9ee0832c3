#!/bin/sh
# The whole test suite from a fresh clone on a fresh machine:
#   1. a virtual environment (.venv, made by scripts/setup.sh from $PYTHON, default
#      python3) with the package and its test extra (pytest, pytest-xdist, hypothesis,
#      dask, sphinx for the documentation build),
#   2. the external tools the report checks use as independent referees
#      (GNU Octave + control package, pdflatex, Chromium, poppler; Debian packages,
#      installed only when missing and only when we can: root or sudo),
#   3. pytest in that environment on up to 4 cores (-n auto; extra arguments are
#      passed on, so -n 0 runs it in one process), everything but the tests marked
#      long; --dist loadgroup keeps the tests of one design plant (xdist_group) on one
#      worker, which designs it once.  The fast loop is python -m pytest -n 2 -m "not slow".
set -eu
cd "$(dirname "$0")/.."
sh scripts/setup.sh test
venv=${SETPOINT_VENV:-.venv}
if [ "$(id -u)" = 0 ] || command -v sudo >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then sh .ci/report-checks.sh --install
  else sudo -n sh .ci/report-checks.sh --install || echo "test.sh: could not install Octave/TeX/Chromium; their tests will skip"
  fi
else
  echo "test.sh: not root: Octave/TeX/Chromium tests skip unless those tools are installed"
fi
exec "$venv/bin/python" -m pytest -n auto --maxprocesses 4 --dist loadgroup "$@"
