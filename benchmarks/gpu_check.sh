#!/usr/bin/env bash
# The GPU check of issue 33 with its defaults, refusing to run where torch sees no GPU:
#   benchmarks/gpu_check.sh OUT_DIR [more benchmarks/gpu_check.py options]
# Writes OUT_DIR/gpu_check.json and OUT_DIR/gpu_check.md; PYTHON picks the interpreter (default: python).
set -euo pipefail
out="${1:?usage: benchmarks/gpu_check.sh OUT_DIR [gpu_check.py options]}"
shift
here="$(cd "$(dirname "$0")" && pwd)"
exec "${PYTHON:-python}" "$here/gpu_check.py" --require-cuda --out "$out" "$@"
