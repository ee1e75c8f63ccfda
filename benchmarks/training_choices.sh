#!/usr/bin/env bash
# The Transporter's training-time choices selected on val (issue 28), at a reduced budget:
#   benchmarks/training_choices.sh DEMOS_DIR OUT_DIR
# Trains one model per candidate on the 10 basic tasks (100 train demos each, oracle maps, cpu-small,
# ITERS iterations with a COOLDOWN-iteration decay), each differing from the shipped recipe in one
# choice, then scores them all with `progport select` on val (gt grounding, EPISODES per task). The
# obj_span candidate changes the lexicon, so it is selected with its own lexicon in a second run.
# Rerun to resume: finished trainings are skipped, others resume, select resumes its episode logs.
# Environment: ITERS (1500), COOLDOWN (250), EPISODES (20), THREADS (1), WORKERS (2),
# PROGPORT (progport). The results are in docs/measurements/2026-12-25-training-choices.md.
set -euo pipefail
data="${1:?usage: benchmarks/training_choices.sh DEMOS_DIR OUT_DIR}"
out="${2:?usage: benchmarks/training_choices.sh DEMOS_DIR OUT_DIR}"
iters="${ITERS:-1500}" cooldown="${COOLDOWN:-250}" episodes="${EPISODES:-20}"
threads="${THREADS:-1}" workers="${WORKERS:-2}" progport="${PROGPORT:-progport}"
here="$(cd "$(dirname "$0")" && pwd)"
mkdir -p "$out"
lexicon="$out/union.lex"  # align's "from A to B" as obj_union(A, B), the choice before obj_span
sed 's/goal(o, obj_span(a, b), to)/goal(o, obj_union(a, b), to)/' \
  "$here/../progport/ccg/lexicons/benchmark.lex" > "$lexicon"
grep -q obj_union "$lexicon" || { echo "error: the shipped lexicon has no obj_span rule to replace" >&2; exit 2; }

finished() {  # RUN ITERS: the run folder holds a model trained to ITERS iterations
  [ -f "$1/model.safetensors" ] && [ "$(tail -n 1 "$1/metrics.csv" | cut -d, -f1)" = "$2" ]
}
train() {  # NAME ITERS COOLDOWN [progport train options...]
  local name=$1 n=$2 cool=$3 resume=()
  shift 3
  finished "$out/$name" "$n" && return 0
  [ -f "$out/$name/checkpoint.safetensors" ] && resume=(--resume)
  echo "train $name"
  "$progport" train --tasks basic --demos 100 --grounding oracle --profile cpu-small --data "$data" \
    --out "$out/$name" --threads "$threads" --iters "$n" --cooldown "$cool" "$@" "${resume[@]}"
}

# The shipped recipe and "no cooldown" share their first ITERS - COOLDOWN iterations.
train base-pre $((iters - cooldown)) 0 --sampling sqrt
for name in base nocool; do
  [ -d "$out/$name" ] || cp -r "$out/base-pre" "$out/$name"
done
train base "$iters" "$cooldown" --sampling sqrt
train nocool "$iters" 0 --sampling sqrt
train gate-suction "$iters" "$cooldown" --sampling sqrt --model place_gate=suction
train sees-pick-off "$iters" "$cooldown" --sampling sqrt --model place_sees_pick=false
train per-task "$iters" "$cooldown" --sampling per-task
train union "$iters" "$cooldown" --sampling sqrt --lexicon "$lexicon"

common=(--tasks basic --grounding gt --action transporter --split val --episodes "$episodes"
  --workers "$workers" --threads 1 --json)
"$progport" select "${common[@]}" --out "$out/select" --checkpoint "$out/base" --checkpoint "$out/nocool" \
  --checkpoint "$out/sees-pick-off" --checkpoint "$out/gate-suction" --checkpoint "$out/per-task"
"$progport" select "${common[@]}" --out "$out/select-union" --checkpoint "$out/union" --lexicon "$lexicon"
