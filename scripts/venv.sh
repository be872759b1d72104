# Sourced by scripts/demo and scripts/test: make ./.venv with Python 3.11 and install the project.
python=${PYTHON:-python3.11}
command -v "$python" >/dev/null 2>&1 || python=python3
"$python" -c 'import sys; sys.exit(sys.version_info[:2] < (3, 11))' || {
  echo "gpdmgraph needs Python 3.11 or newer (found $("$python" --version 2>&1))" >&2; exit 2; }
[ -x .venv/bin/python ] || "$python" -m venv .venv
stamp=.venv/.installed-$(cat pyproject.toml constraints.txt | sha1sum | cut -c1-12)-${GPDMGRAPH_EXTRAS:-none}
if [ ! -f "$stamp" ]; then
  # setuptools warns about every editable install in a box of asterisks; it is not a problem
  # here, and a new user should not have to read it; nor pip's warnings about index locations
  # this machine does not have (-qq: errors still show)
  pip_install() { PYTHONWARNINGS=ignore .venv/bin/python -m pip install --quiet --quiet "$@"; }
  pip_install --upgrade pip
  # constraints.txt: the versions the README's numbers were measured with
  if [ -n "${GPDMGRAPH_EXTRAS:-}" ]; then
    pip_install -c constraints.txt -e ".[${GPDMGRAPH_EXTRAS}]"
  else
    pip_install -c constraints.txt -e .
  fi
  unset -f pip_install
  touch "$stamp"
fi
