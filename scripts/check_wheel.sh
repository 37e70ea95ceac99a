#!/usr/bin/env bash
# Build the wheel, install it (after the pinned CPU torch) into a fresh virtualenv, and use it as a
# new user would, from a folder outside the repository that has its own `envs/` package:
# the README's example (at 2,000 steps), every CLI verb, the zoo entry points, and the typing.
# PYTHON only makes that virtualenv: the check needs nothing of the repository's own .venv, so
# `make test` runs it beside the .venv's install. The wheel is built from a copy of the files it
# is made of, so this build and the editable install never write the same egg-info folder.
#   usage: scripts/check_wheel.sh PYTHON TORCH_REQUIREMENT
set -euo pipefail
python=${1:?python}
torch=${2:?torch requirement}
repo=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "== making a fresh virtualenv"
"$python" -m venv "$work/venv"
venv_python="$work/venv/bin/python"
install() {  # pip's output goes to a log, shown only when it fails
    "$venv_python" -m pip install -q "$@" >"$work/pip.log" 2>&1 || { cat "$work/pip.log"; exit 1; }
}
install --upgrade pip

echo "== building the wheel"
"$venv_python" - "$repo" "$work/source" <<'PY'
import shutil, sys
from pathlib import Path
repo, source = Path(sys.argv[1]), Path(sys.argv[2])
skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
for name in ("pyproject.toml", "README.md", "LICENSE"):
    source.mkdir(exist_ok=True)
    shutil.copy2(repo / name, source / name)
for name in ("sb3_hfql", "envs"):
    shutil.copytree(repo / name, source / name, ignore=skip)
PY
"$venv_python" -m pip wheel -q --no-deps --wheel-dir "$work/dist" "$work/source" >"$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
wheel=$(ls "$work"/dist/sb3_hfql-*.whl)
"$venv_python" - "$wheel" <<'PY'
import sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
top = sorted({n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")})
assert top == ["sb3_hfql"], f"the wheel's top-level entries must be only sb3_hfql, got {top}"
for needed in ("sb3_hfql/py.typed", "sb3_hfql/hyperparams/hfql.yml", "sb3_hfql/envs/__init__.py"):
    assert needed in names, f"{needed} is missing from the wheel"
assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), "LICENSE is missing from the wheel"
print(f"wheel: {len(names)} files, top-level {top}")
PY

echo "== installing it"
install "$torch"
install "$wheel[zoo,plot]" mypy

echo "== using it from a project with its own envs/ package"
project="$work/project"
mkdir -p "$project/envs"
cat >"$project/envs/__init__.py" <<'PY'
"""The user's own envs package: importing sb3_hfql must not shadow it."""
import gymnasium as gym

OWNER = "user"
if "user/Corridor-v0" not in gym.registry:
    gym.register(id="user/Corridor-v0", entry_point="gymnasium.envs.classic_control:MountainCarEnv")
PY
cd "$project"
export PATH="$work/venv/bin:$PATH" MPLBACKEND=Agg
unset PYTHONPATH

# The README's first example, with 2,000 training steps instead of 50,000.
"$venv_python" - "$repo/README.md" >readme_example.py <<'PY'
import re, sys
text = open(sys.argv[1], encoding="utf-8").read()
block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
assert "learn(50_000" in block, "the README's first example changed: update scripts/check_wheel.sh"
print(block.replace("learn(50_000", "learn(2_000"))
PY
python readme_example.py
python - <<'PY'
import gymnasium as gym
import envs
import sb3_hfql

assert envs.OWNER == "user", "import envs returned sb3-hfql's package, not the user's"
gym.make("user/Corridor-v0")
gym.make("sb3_hfql/RobotNav-v0")
assert sb3_hfql.envs.__name__ == "sb3_hfql.envs" and "site-packages" in sb3_hfql.__file__
print("the user's envs is theirs; sb3_hfql/ ids are registered")
PY

sb3-hfql --version
sb3-hfql train MountainCarContinuous-v0 --steps 2000 --seed 0 --output runs/mcc
sb3-hfql train MountainCar-v0 --tuned --steps 2000 --output runs/mc
sb3-hfql evaluate runs/mcc.zip MountainCarContinuous-v0 --episodes 2
sb3-hfql rules runs/mcc.zip --sort-by visits --top 3 --input-names position,velocity
sb3-hfql plot runs/mcc.zip --output-dir runs/plots
sb3-hfql export runs/mcc.zip runs/mcc_export
sb3-hfql evaluate runs/mcc_export.json MountainCarContinuous-v0 --episodes 2
test -s runs/plots/partition.png
sb3-hfql-zoo --env MountainCar-v0 -n 2000 -f logs --eval-freq -1 --verbose 0
test -s logs/hfql/MountainCar-v0_1/MountainCar-v0.zip
sb3-hfql-zoo-enjoy --env MountainCar-v0 -f logs --no-render -n 300 --exp-id 1 >enjoy.log
grep -q "Episode Reward" enjoy.log
sb3-hfql-zoo-record-video --help >record_video_help.txt  # the entry point is installed
grep -q hfql record_video_help.txt                         # and registers hfql in the zoo

cat >typed.py <<'PY'
from sb3_hfql import HFQL

model = HFQL("MountainCarContinuous-v0")
reveal_type(model.learn(10))
PY
mypy typed.py | tee mypy.log
grep -q 'Revealed type is "sb3_hfql.hfql.HFQL"' mypy.log
echo "== the wheel works from outside the repository"
