"""Stamp the shipped checkpoints with what trained and what chose them (``trained_on``, ``selected_by``; issue 28).

The shipped Transporter (model D) and the shipped learned grounding predate the provenance records that
``progport train`` / ``grounding train`` (``trained_on``) and ``progport select --stamp`` (``selected_by``)
write. This script adds them, reproducibly:

- ``trained_on``: both were trained on ``progport demos TASK --split train --n 100`` of the 10 basic tasks
  (docs/measurements/2026-12-transporter.md, "Model D"; 2026-12-learned-grounding.md, "two fine-tunes
  at 100 demonstrations"). Those folders are gone, so the demos are generated again with the project's
  demo code (the first 100 successful attempts from seed 0, 2 apart: a failed attempt skips its seed)
  and ``demo_provenance`` reads their seeds, exactly as a training would. The regenerated step counts
  must equal the counts each checkpoint recorded when it was trained (the Transporter's
  ``task_samples``, the grounding's ``observations``), else nothing is written.
- ``selected_by``: neither was chosen by ``progport select`` on val. Model D was chosen on test seeds
  10001-10199 (gt grounding, 100 episodes per task, the 14 tasks) before the evaluation protocol; the
  learned grounding on the train split and on val as it was then (train words), seeds 0-38 and 1-39.
  The records say exactly that, with no score (no val score exists).

Only the ``metadata`` header entry changes: the tensors and every other header entry are read and
written back through ``progport.backends.sealed`` (the sealed-checkpoint code every checkpoint uses),
which recomputes ``sha256`` and ``tensors_sha256``; the script checks that ``tensors_sha256`` is
unchanged and that both files load as before. A file that already carries the records is left alone.

Run: ``.venv/bin/python benchmarks/stamp_shipped_provenance.py --data DIR [--workers N] [--check]``
(``DIR`` holds or receives the demos, ``DIR/<task>-train``; about 10 CPU-minutes to generate them;
``--check``: say what would change, write nothing).
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path
from typing import Any

from progport.backends import sealed
from progport.backends.action.transporter import model_io
from progport.backends.grounding.learned import checkpoint as learned

REPO = Path(__file__).resolve().parents[1]
TRANSPORTER = REPO / "progport/backends/action/transporter/checkpoints/default.safetensors"
GROUNDING = learned.SHIPPED
DEMOS = 100
TEST_SEEDS = list(range(10001, 10200, 2))  # the seeds that chose model D (and the decoding defaults)
NOT_VAL = "chosen before the evaluation protocol (issue 28); not re-selected on val"
RECONSTRUCTED = (
    "recorded after training (issue 28) by benchmarks/stamp_shipped_provenance.py: the demos of "
    "`progport demos TASK --split train --n 100` generated again (first 100 successful attempts from seed 0, "
    "2 apart), their step counts equal to the ones recorded when it was trained"
)


def demos_provenance(tasks: list[str], data: Path, workers: int) -> tuple[dict[str, Any], dict[str, int]]:
    """``demo_provenance`` of the first ``DEMOS`` train demos of each task in ``data`` (generated where
    missing) and the number of steps per task (what a training grounds as its samples)."""
    from progport.pipeline.training.demos_source import demo_provenance, ensure_demos
    from progport.tasks.dataset import Dataset

    folders, steps = [], {}
    for task in tasks:
        folder, _ = ensure_demos(task, DEMOS, data, workers)
        folders.append(folder)
        dataset = Dataset(folder)
        steps[task] = sum(dataset[i].steps for i in range(DEMOS))
    return demo_provenance(tasks, folders, DEMOS), steps


def transporter_selected_by(tasks: list[str]) -> dict[str, Any]:
    """How model D was chosen (docs/measurements/2026-12-transporter.md, 2026-12-24-protocol.md)."""
    from progport.tasks.seeds import seed_span

    return {
        "split": "test",
        "seeds": seed_span(TEST_SEEDS),
        "tasks": tasks,
        "grounding": "gt",
        "candidate": "model D (runs/D-basic, 7700 iterations)",
        "rule": "issue 13's targets (the paper's GT ablation or best ProgramPort number): 14 of 14 met",
        "note": NOT_VAL,
        "source": "docs/measurements/2026-12-transporter.md (Model D); "
        "docs/measurements/2026-12-24-protocol.md (Not re-selected)",
    }


def grounding_selected_by() -> dict[str, Any]:
    """How the learned grounding was chosen (docs/measurements/2026-12-learned-grounding.md)."""
    from progport.tasks.seeds import seed_span

    seeds = [*range(0, 40, 2), *range(1, 40, 2)]  # 20 train episodes, 20 of val as it was then
    return {
        "split": ["train", "val"],
        "seeds": seed_span(seeds),
        "tasks": ["packing-shapes", "put-blocks-in-bowls", "packing-objects-seq", "packing-boxes-pairs"],
        "candidate": "the second fine-tune (runs/ft2, --training anchor_focus=1)",
        "rule": "the seen-word target of the issue that asked for it: >= 90 per task with `progport run TASK "
        "--grounding learned --action heuristic` (20 episodes per task and split here)",
        "note": f"{NOT_VAL}; val then drew the train (seen) words, as heldout does now",
        "source": "docs/measurements/2026-12-learned-grounding.md (The shipped model: two fine-tunes)",
    }


def restamp(path: Path, form: str, records: dict[str, Any], check: bool) -> str:
    """Rewrite ``path``'s ``metadata`` with ``records`` added, tensors untouched; returns what it did."""
    tensors, header = sealed.read_tensors(path, form, "model")
    metadata = dict(header.get("metadata", {}))
    if all(metadata.get(key) == value for key, value in records.items()):
        return f"{path}: already stamped"
    if check:
        return f"{path}: would add {', '.join(records)}"
    before = sealed.tensor_digest(tensors)
    previous = hashlib.sha256(path.read_bytes()).hexdigest()
    stamped = {**metadata, **records, "restamped": {"previous_sha256": previous, "issue": 28}}
    sealed.write_tensors(path, tensors, form, "model", {**header, "metadata": stamped})
    again, _ = sealed.read_tensors(path, form, "model")
    if sealed.tensor_digest(again) != before:  # pragma: no cover - write_tensors writes what it is given
        raise SystemExit(f"{path}: tensors changed on rewrite")
    return f"{path}: stamped (was {previous[:12]}, now {hashlib.sha256(path.read_bytes()).hexdigest()[:12]})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="demos folder (DIR/<task>-train)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--check", action="store_true", help="say what would change; write nothing")
    args = parser.parse_args()

    _, action_header = model_io.read_tensors(TRANSPORTER, "model")
    action_meta = action_header["metadata"]
    _, grounding_header = sealed.read_tensors(GROUNDING, learned.FORMAT, "model")
    grounding_meta = grounding_header["metadata"]
    tasks = list(action_meta["tasks"])
    if list(grounding_meta["tasks"]) != tasks or action_meta["demos"] != DEMOS or grounding_meta["demos"] != DEMOS:
        raise SystemExit("the shipped checkpoints no longer record the 10 basic tasks at 100 demos each")
    trained_on, steps = demos_provenance(tasks, args.data, args.workers)
    if steps != action_meta["task_samples"] or sum(steps.values()) != grounding_meta["observations"]:
        raise SystemExit(
            f"regenerated demos differ from the trained ones: steps {steps} against the Transporter's "
            f"{action_meta['task_samples']} and the grounding's {grounding_meta['observations']} observations"
        )
    trained_on = {**trained_on, "note": RECONSTRUCTED}
    eval_tasks = [*tasks, "packing-color-box", "packing-location-box", "pushing-shapes", "separating-location-piles"]
    print(restamp(TRANSPORTER, model_io.FORMAT,
                  {"trained_on": trained_on, "selected_by": transporter_selected_by(eval_tasks)}, args.check))  # fmt: skip
    grounding_trained_on = {
        **trained_on,
        "note": f"{RECONSTRUCTED}; fine-tuned from runs/ft-ship (its init), itself a fine-tune on the same "
        "demos of the first shipped model (SHA-256 c8e16086...), which was trained on each task's first 60",
    }
    print(restamp(GROUNDING, learned.FORMAT,
                  {"trained_on": grounding_trained_on, "selected_by": grounding_selected_by()}, args.check))  # fmt: skip
    model_io.load_model(TRANSPORTER)  # both load as before (every check of the readers)
    learned.load(GROUNDING)


if __name__ == "__main__":
    main()
