#!/usr/bin/env bash
# Build (once) the separate environment in which the real lerobot 0.4.4 loads our datasets.
# lerobot >= 0.5 needs Python 3.12; 0.4.4 runs on 3.11 with torch 2.14.1 + torchvision 0.29.1
# (the CPU torch 2.13.0 build used by the main venv cannot import PyPI's torchvision).
# Usage: make_lerobot_env.sh DIR   -- DIR is created, and reused when it holds a finished env
# built from the same lock. The versions come from $GAITDATA_LEROBOT_LOCK (default
# requirements/lerobot.txt, pip constraints; `make lock` regenerates it); set it empty for the
# newest releases the ranges below allow (`make test-latest`).
set -euo pipefail
dir="${1:?usage: make_lerobot_env.sh DIR}"
py="${PYTHON:-python3}"
here="$(cd "$(dirname "$0")" && pwd)"
lock="${GAITDATA_LEROBOT_LOCK-$here/../../requirements/lerobot.txt}"
if [ -n "$lock" ]; then
    c=(-c "$lock")
    stamp="$(sha256sum "$lock" | cut -d' ' -f1)"
else
    c=()
    stamp="latest"
fi
if [ -f "$dir/.complete" ] && [ "$(cat "$dir/.complete")" = "$stamp" ]; then exit 0; fi
rm -rf "$dir"
"$py" -m venv "$dir"
"$dir/bin/pip" install -q --upgrade "${c[@]}" pip
"$dir/bin/pip" install -q "${c[@]}" torch==2.14.1 torchvision==0.29.1
"$dir/bin/pip" install -q "${c[@]}" --no-deps lerobot==0.4.4
"$dir/bin/pip" install -q "${c[@]}" "datasets>=4,<5" "huggingface-hub<0.36" "av<16" jsonlines \
    draccus==0.10.0 einops "packaging<26" termcolor "deepdiff>=7,<9" gymnasium accelerate pandas \
    pyarrow numpy
"$dir/bin/python" -c "from lerobot.datasets.lerobot_dataset import LeRobotDataset; print('lerobot ok')"
echo "$stamp" > "$dir/.complete"
