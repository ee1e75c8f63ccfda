#!/usr/bin/env bash
# The paper's Tables 1-3 at the shipped model's budget (issue 32), every method on equal terms:
#   benchmarks/paper_tables.sh OUT_DIR [zero-shot|gt-ablation|compositional ...]
# One multi-task model per method and grounding on the 10 basic tasks (100 train demos each, 7,700
# iterations with a 1,200-iteration decay, per-task sampling by the square root of its steps, seed 0):
# progport with the stand-in CLIP through MaskCLIP, with the learned grounding and with the oracle
# (privileged), the CLIPort-style baseline with MiniLM and with the stand-in's CLIP towers. Each table is
# evaluated on 100 test episodes per cell from seed 10201 (seeds below it were looked at while building).
# The tables share OUT_DIR/data, OUT_DIR/models and OUT_DIR/evals: every model is trained once, and
# gt-ablation plays only its gt episodes after zero-shot. Rerun to resume (trainings from their last
# checkpoint, evaluations from their episode logs). Tables: OUT_DIR/<table>/results.md (.json, .png).
# Environment: THREADS (torch threads per worker, 1), WORKERS (2), EPISODES (100), PROGPORT (progport).
# On 2 CPU cores this is about 20 CPU-hours; the measured run is in docs/measurements/2026-12-25-tables.md.
set -euo pipefail
out="${1:?usage: benchmarks/paper_tables.sh OUT_DIR [table ...]}"
shift
tables=("$@")
[ ${#tables[@]} -gt 0 ] || tables=(zero-shot gt-ablation compositional)
progport="${PROGPORT:-progport}"
for table in "${tables[@]}"; do
  case "$table" in
    zero-shot | compositional) methods=progport,cliport ;;
    gt-ablation) methods=progport ;;
    *) echo "error: unknown table '$table' (zero-shot, gt-ablation or compositional)" >&2; exit 2 ;;
  esac
  "$progport" experiment "$table" --methods "$methods" --grounding maskclip,learned,oracle \
    --clip-checkpoint builtin --settings multi --demos 100 --iters 7700 --cooldown 1200 --sampling sqrt \
    --profile cpu-small --episodes "${EPISODES:-100}" --split test --eval-seed 10201 \
    --threads "${THREADS:-1}" --workers "${WORKERS:-2}" \
    --data "$out/data" --models "$out/models" --evals "$out/evals" --out "$out/$table" --json
done
