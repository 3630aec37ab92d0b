#!/usr/bin/env bash
# Build the manipctl docs: HTML into docs/_build/html (or $1), warnings are errors.
#
#   docs/build.sh                 # offline build
#   MANIPCTL_DOCS_ONLINE=1 docs/build.sh   # also resolve intersphinx links
#
# The lessons are executed by docs/_ext/nbstore.py, two at a time, into
# docs/_build/executed/ (or $MANIPCTL_NB_STORE), and only when their text or
# the package code changed since: the test suite shares that store, so a
# build after `make test` executes nothing.
#
# Needs the docs extra (pip install -e ".[docs]") and npm the first time, to
# fetch MathJax from the npm registry into docs/_vendor (git-ignored).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="${1:-$here/_build/html}"
# The project's venv if there is one (make setup), else whatever python is on PATH.
python="${PYTHON:-}"
if [ -z "$python" ]; then
    if [ -x "$here/../.venv/bin/python" ]; then python="$here/../.venv/bin/python"; else python=python3; fi
fi
"$python" "$here/_ext/vendor_mathjax.py" >/dev/null
exec "$python" -m sphinx -W --keep-going -b html -j 1 \
    -d "$here/_build/doctrees" "$here" "$out"
