#!/bin/sh
# The whole test suite from a fresh clone on a fresh machine:
#   1. the Python package with its test extra (pytest, pytest-xdist, hypothesis, dask),
#   2. the external tools the report checks use as independent referees
#      (GNU Octave + control package, pdflatex, Chromium, poppler; Debian packages,
#      installed only when missing and only when we can: root or sudo),
#   3. python -m pytest on up to 4 cores (-n auto; extra arguments are passed on, so
#      -n 0 runs it in one process).
set -eu
cd "$(dirname "$0")/.."
python -m pip install -q --disable-pip-version-check -e ".[test]"
if [ "$(id -u)" = 0 ] || command -v sudo >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then sh .ci/report-checks.sh --install
  else sudo -n sh .ci/report-checks.sh --install || echo "test.sh: could not install Octave/TeX/Chromium; their tests will skip"
  fi
else
  echo "test.sh: not root: Octave/TeX/Chromium tests skip unless those tools are installed"
fi
exec python -m pytest -n auto --maxprocesses 4 "$@"
