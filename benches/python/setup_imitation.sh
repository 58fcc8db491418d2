#!/usr/bin/env bash
# A separate virtual environment with `imitation` (it pins an old Gymnasium) and the eirl wheel,
# for benches/python/imitation_reference.py and benches/python/bench_mce.py. Run `make wheel`
# first so that dist/ holds the wheel. Not a dependency of EIRL.
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV=${VENV_IMITATION:-.venv-imitation}
python3 -m venv "$VENV"
"$VENV/bin/pip" install -q "imitation==1.0.1" "numpy<2"
"$VENV/bin/pip" install -q --force-reinstall --no-deps dist/eirl-*.whl
"$VENV/bin/python" -c "import imitation, eirl; print('imitation', imitation.__version__, 'eirl', eirl.__version__)"
