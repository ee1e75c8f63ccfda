"""Benchmark vocabulary and its seen/unseen splits: colours, kitting shapes, household objects.

Shared by the simulator (what appears in scenes and instructions) and by the lexicon tests (the
shipped lexicon may only contain train-split words). Colours and shapes follow CLIPort; the
household object set is progport's own (CLIPort's scanned meshes are not redistributable).
"""

from __future__ import annotations

from typing import Final

COLORS: Final[dict[str, tuple[int, int, int]]] = {
    "blue": (78, 121, 167),
    "red": (255, 87, 89),
    "green": (89, 169, 79),
    "orange": (242, 142, 43),
    "yellow": (237, 201, 72),
    "purple": (176, 122, 161),
    "pink": (255, 157, 167),
    "cyan": (118, 183, 178),
    "brown": (156, 117, 95),
    "white": (255, 255, 255),
    "gray": (186, 176, 172),
}
TRAIN_COLORS: Final = ("blue", "red", "green", "yellow", "brown", "gray", "cyan")
TEST_COLORS: Final = ("blue", "red", "green", "orange", "purple", "pink", "white")

# Kitting shapes in CLIPort's index order; names as they appear in instructions.
SHAPES: Final = (
    "letter R shape", "letter A shape", "triangle", "square", "plus", "letter T shape", "diamond",
    "pentagon", "rectangle", "flower", "star", "circle", "letter G shape", "letter V shape",
    "letter E shape", "letter L shape", "ring", "hexagon", "heart", "letter M shape",
)  # fmt: skip
TRAIN_SHAPES: Final = SHAPES[:14]
TEST_SHAPES: Final = SHAPES[14:]

# progport's household object set: recognisable objects built from primitives.
TRAIN_OBJECTS: Final = (
    "alarm clock", "toy school bus", "dog statue", "frypan", "porcelain cup", "silver tape",
    "yellow tape", "crayon box", "office depot box", "magnifying glass", "honey dipper", "can opener",
    "tablet", "hard drive", "scissors", "spatula with red head", "rhino figure", "bull figure",
    "mario figure", "black fedora", "black sandal", "green and yellow striped towel",
    "nintendo cartridge", "butterfinger chocolate", "c clamp", "red and black flashlight",
)  # fmt: skip
TEST_OBJECTS: Final = (
    "hammer", "screwdriver", "lion figure", "toy train", "red cup", "brown fedora", "dinosaur figure",
    "unicorn toy", "porcelain spoon", "porcelain salad plate", "red and white striped towel",
    "ball puzzle", "pepsi max box", "white razer mouse",
)  # fmt: skip

SPLITS: Final = ("train", "val", "test", "heldout")

# Which vocabulary each split draws its words from. As in CLIPort (``TRAIN_COLORS if mode == 'train'
# else EVAL_COLORS``), every split but train uses the unseen (test) words: val selects checkpoints and
# options on unseen words, test reports them. ``heldout`` is progport's own seen-word split (train
# words, seeds no demonstration uses) for the seen-vs-unseen comparisons.
SPLIT_VOCABULARY: Final[dict[str, str]] = {"train": "train", "val": "test", "test": "test", "heldout": "train"}
# The rule before CLIPort's was followed (episode files of format version 2 or older): val used the
# train words.
LEGACY_SPLIT_VOCABULARY: Final[dict[str, str]] = {"train": "train", "val": "train", "test": "test"}


def vocabulary_of(split: str) -> str:
    """``"train"`` (seen words) or ``"test"`` (unseen words): the vocabulary ``split`` draws from."""
    return SPLIT_VOCABULARY.get(split, "train")


def follows_new_rule(split: str) -> bool:
    """Whether CLIPort's rule changed ``split``'s words or added the split (val, heldout): episode files,
    demo folders and evaluation logs of such a split made under the old rule must not be continued."""
    return LEGACY_SPLIT_VOCABULARY.get(split) != vocabulary_of(split)


def colors_for(split: str) -> tuple[str, ...]:
    """Colours used by ``split`` (val and test: the test colours, as in CLIPort; train and heldout: train)."""
    return TEST_COLORS if vocabulary_of(split) == "test" else TRAIN_COLORS


def shapes_for(split: str) -> tuple[str, ...]:
    """Kitting shapes used by ``split`` (same rule as ``colors_for``)."""
    return TEST_SHAPES if vocabulary_of(split) == "test" else TRAIN_SHAPES


def objects_for(split: str) -> tuple[str, ...]:
    """Household object names used by ``split`` (same rule as ``colors_for``)."""
    return TEST_OBJECTS if vocabulary_of(split) == "test" else TRAIN_OBJECTS


def words(names: tuple[str, ...]) -> set[str]:
    """Lower-case words of a list of names ("letter R shape" -> {"letter", "r", "shape"})."""
    return {w.lower() for name in names for w in name.split()}


def all_words() -> frozenset[str]:
    """Words of every colour, shape and object name of any split (what a task's slots may bring)."""
    return frozenset(words(tuple(COLORS)) | words(SHAPES) | words(TRAIN_OBJECTS) | words(TEST_OBJECTS))


def test_only_words() -> set[str]:
    """Words of test-split colours, shapes and objects absent from the train split.

    The shipped lexicon may contain none of them: at test time they must reach the parser through
    syntactic bootstrapping, as in the paper's protocol. (Train object names avoid test colours.)
    """
    seen = words(TRAIN_COLORS) | words(TRAIN_SHAPES) | words(TRAIN_OBJECTS)
    unseen = words(TEST_COLORS) | words(TEST_SHAPES) | words(TEST_OBJECTS)
    return unseen - seen


def word_kinds() -> dict[str, str]:
    """Kind of each colour and shape word ("color" or "shape"): words of one kind name rival properties
    of an object (a thing is red or blue, a T or a V), which a grounding may score against each other."""
    shape_words = words(SHAPES) - {"letter", "shape"}
    return {**{color: "color" for color in COLORS}, **{word: "shape" for word in sorted(shape_words)}}
