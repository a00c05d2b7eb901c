#!/usr/bin/env bash
# Build (once) a separate environment in which a real lerobot release loads our datasets.
# Two are used by the tests (tests/compat/lerobot_compat.py, ENVS):
#   .cache/lerobot-env         lerobot 0.4.4 on Python 3.11 (the newest release for 3.11), lock
#                              requirements/lerobot.txt; torch 2.14.1 + torchvision 0.29.1 (the
#                              CPU torch 2.13.0 build used by the main venv cannot import PyPI's
#                              torchvision);
#   .cache/lerobot-latest-env  the current release (0.6.x: Python >= 3.12), lock
#                              requirements/lerobot-latest.txt; torch in lerobot's own range.
# Usage: make_lerobot_env.sh DIR   -- DIR is created, and reused when it holds a finished env
# built from the same lock. Parameters (environment variables):
#   PYTHON                    interpreter the venv is made from (default python3)
#   GAITDATA_LEROBOT_VERSION  pip version spec of lerobot (default ==0.4.4; e.g. ">=0.5")
#   GAITDATA_LEROBOT_LOCK     pip constraints (default requirements/lerobot.txt; `make lock`
#                             regenerates it); set it empty for the newest releases the ranges
#                             below allow (`make lock`, `make test-latest`).
# Only what `LeRobotDataset` imports is installed; lerobot itself goes in with --no-deps (its
# full dependency list pulls robot, video and training packages the dataset code never imports).
set -euo pipefail
dir="${1:?usage: make_lerobot_env.sh DIR}"
py="${PYTHON:-python3}"
spec="${GAITDATA_LEROBOT_VERSION:-==0.4.4}"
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
case "$spec" in
    ==0.4.*)  # Python 3.11
        "$dir/bin/pip" install -q "${c[@]}" torch==2.14.1 torchvision==0.29.1
        "$dir/bin/pip" install -q "${c[@]}" --no-deps "lerobot$spec"
        "$dir/bin/pip" install -q "${c[@]}" "datasets>=4,<5" "huggingface-hub<0.36" "av<16" \
            jsonlines draccus==0.10.0 einops "packaging<26" termcolor "deepdiff>=7,<9" gymnasium \
            accelerate pandas pyarrow numpy
        ;;
    *)  # lerobot >= 0.5 (Python >= 3.12): what the dataset code imports, in ranges that both
        # 0.6.x and 0.7.x declare (core + `dataset` extra), resolved together in one pip run;
        # its opencv-python-headless and cmake are left out (pip names them as "not installed")
        "$dir/bin/pip" install -q "${c[@]}" "torch>=2.7,<2.12" "torchvision>=0.22,<0.27" \
            "datasets>=4.8,<5" "huggingface-hub>=1.31,<2" "av>=15,<16" "jsonlines>=4,<5" \
            "draccus>=0.11.6,<0.12" "einops>=0.8,<0.9" "packaging>=24.2,<26" "termcolor>=2.4,<4" \
            "pandas>=2,<3" "pyarrow>=21,<30" "numpy>=2,<2.3" "pillow>=10,<13" \
            "safetensors>=0.4.3,<1" "gymnasium>=1.1.1,<2" "tqdm>=4.66,<5" "requests>=2.32,<3"
        "$dir/bin/pip" install -q "${c[@]}" --no-deps "lerobot$spec"
        ;;
esac
"$dir/bin/python" -c "from lerobot.datasets.lerobot_dataset import LeRobotDataset; print('lerobot ok')"
echo "$stamp" > "$dir/.complete"
