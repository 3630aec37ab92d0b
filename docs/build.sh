#!/usr/bin/env bash
# Build the manipctl docs: HTML into docs/_build/html (or $1), warnings are errors.
#
#   docs/build.sh                 # offline build, notebooks executed
#   MANIPCTL_DOCS_ONLINE=1 docs/build.sh   # also resolve intersphinx links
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
unset MPLBACKEND   # an inherited Agg backend would drop every notebook plot
"$python" "$here/_ext/vendor_mathjax.py" >/dev/null
exec "$python" -m sphinx -W --keep-going -b html -j 1 \
    -d "$here/_build/doctrees" "$here" "$out"
