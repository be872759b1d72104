# Sourced by scripts/demo and scripts/test: make ./.venv with Python 3.11 and install the project.
python=${PYTHON:-python3.11}
command -v "$python" >/dev/null 2>&1 || python=python3
"$python" -c 'import sys; sys.exit(sys.version_info[:2] < (3, 11))' || {
  echo "gpdmgraph needs Python 3.11 or newer (found $("$python" --version 2>&1))" >&2; exit 2; }
[ -x .venv/bin/python ] || "$python" -m venv .venv
stamp=.venv/.installed-$(cat pyproject.toml | sha1sum | cut -c1-12)-${GPDMGRAPH_EXTRAS:-none}
if [ ! -f "$stamp" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  if [ -n "${GPDMGRAPH_EXTRAS:-}" ]; then
    .venv/bin/python -m pip install --quiet -e ".[${GPDMGRAPH_EXTRAS}]"
  else
    .venv/bin/python -m pip install --quiet -e .
  fi
  touch "$stamp"
fi
