"""The paper's experiment tables: which tasks each evaluates and what each setting trains on.

``single`` trains one model per evaluated task on that task's sources (the task itself for a basic
task; for a compositional task the basic tasks the paper's appendix names as its building blocks);
``multi`` trains one model on the table's multi-task set (all basic tasks, as in the paper) and
evaluates it on every task. Compositional tasks have only a test split: they are never trained on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

from progport.registry import Registry
from progport.tasks.registry import BASIC_TASKS, COMPOSITIONAL_TASKS, PREPOSITION_TASKS


@dataclass(frozen=True)
class TableSpec:
    """One of the paper's tables as an experiment."""

    name: str
    paper_table: str  # e.g. "Table 1"
    title: str
    eval_tasks: tuple[str, ...]
    sources: Mapping[str, tuple[str, ...]]  # evaluated task -> training tasks of its single model
    multi_tasks: tuple[str, ...]  # training tasks of the multi model with every task chosen
    methods: tuple[str, ...] = ("progport", "cliport")
    ablation: bool = False  # also evaluate progport's models with ground-truth grounding

    def training_tasks(self, setting: str, task: str, chosen: Sequence[str]) -> tuple[str, ...]:
        """What the ``setting`` model evaluated on ``task`` trains on (``chosen``: the evaluated tasks).

        With a subset of the table's tasks chosen, ``multi`` trains on the union of their sources.
        """
        if setting == "single":
            return self.sources[task]
        if set(chosen) == set(self.eval_tasks):
            return self.multi_tasks
        return tuple(sorted({source for t in chosen for source in self.sources[t]}))


TABLES: Registry[TableSpec] = Registry("experiment table")

_SELF = MappingProxyType({task: (task,) for task in (*BASIC_TASKS, *PREPOSITION_TASKS)})

TABLES.add(
    "zero-shot",
    TableSpec(
        "zero-shot",
        "Table 1",
        "Zero-shot generalization: the 10 basic tasks, unseen split",
        BASIC_TASKS,
        _SELF,
        BASIC_TASKS,
    ),
)
TABLES.add(
    "compositional",
    TableSpec(
        "compositional",
        "Table 2",
        "Compositional generalization: trained on basic tasks, evaluated on the 4 compositional tasks",
        COMPOSITIONAL_TASKS,
        MappingProxyType(
            {  # the building blocks named in the paper's appendix (Sec. A, compositional tasks)
                "packing-color-box": ("packing-boxes-pairs", "packing-shapes"),
                "packing-location-box": ("assembling-kits", "packing-shapes"),
                "separating-location-piles": ("assembling-kits", "separating-small-piles"),
                "pushing-shapes": (
                    "assembling-kits",
                    "packing-shapes",
                    "separating-large-piles",
                    "separating-small-piles",
                ),
            }
        ),
        BASIC_TASKS,
    ),
)
TABLES.add(
    "gt-ablation",
    TableSpec(
        "gt-ablation",
        "Table 3",
        "Disentanglement of perception and action: the main grounding vs ground-truth masks",
        (
            "packing-shapes",
            "packing-objects-seq",
            "assembling-kits",
            "separating-small-piles",
            "put-blocks-in-bowls",
        ),
        _SELF,
        BASIC_TASKS,
        methods=("progport",),
        ablation=True,
    ),
)
TABLES.add(
    "prepositions",
    TableSpec(
        "prepositions",
        "Table 6",
        "Prepositions (the relate operator): packing-prepositions zero-shot, nested prepositions composed",
        PREPOSITION_TASKS,
        MappingProxyType(
            {
                "packing-prepositions": ("packing-prepositions",),
                "packing-nested-prepositions": ("packing-prepositions", "packing-shapes"),
            }
        ),
        ("packing-prepositions", "packing-shapes"),
    ),
)
