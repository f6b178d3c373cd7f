#!/usr/bin/env bash
# Creates .venv-gym (beside this repository's README) with the pinned Gymnasium, Box2D and
# MuJoCo the bridge runs on. `gym:` plant names find it when run from the repository's
# root; elsewhere set TAAC_GYM_PYTHON to the interpreter this prints.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv-gym
.venv-gym/bin/pip install --quiet -r firmware-sim/bridge/requirements.txt
.venv-gym/bin/python -c "import gymnasium, Box2D, mujoco; print('gymnasium', gymnasium.__version__, '- Box2D', Box2D.__version__, '- mujoco', mujoco.__version__)"
echo "bridge Python: $(pwd)/.venv-gym/bin/python"
