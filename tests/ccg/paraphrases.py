"""Everyday phrasings of benchmark instructions and the programs they must parse to.

Two sources, grouped by phrasing family:

* ``REGRESSIONS``: hand-written sentences from the "phrasings people type" issue, each with its
  program built with the DSL helpers (never with the lexicon);
* ``paraphrase_set``: rewrites of generated template sentences (``progport.testing.templates``, train
  and test split, so unseen vocabulary is mixed in) that must keep the template's program.
"""

from __future__ import annotations

import random
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from progport.core import vocabulary
from progport.dsl.program import Call, action, concept, filters, relation
from progport.testing.templates import TemplateSentence, covering_sentences


@dataclass(frozen=True)
class Paraphrase:
    """One phrasing, its family and the program it must parse to."""

    family: str
    text: str
    program: Call
    tasks: tuple[str, ...] = ()  # the template tasks it rewrites (none for a regression)


def _do(verb: str, pick: Call, place: Call, rel: str = "in") -> Call:
    return Call("do", (Call("goal", (pick, place, relation(rel))), action(verb)))


def _operands(obj: Call) -> list[Call]:
    if obj.op != "obj_union":
        return [obj]
    return [part for arg in obj.args if isinstance(arg, Call) for part in _operands(arg)]


def _union(*objs: Call) -> Call:
    """The union of ``objs``, nested to the right and flat (union is associative: programs are)."""
    parts = [part for obj in objs for part in _operands(obj)]
    return parts[0] if len(parts) == 1 else Call("obj_union", (parts[0], _union(*parts[1:])))


def _do_goals(verb: str, *plans: Call) -> Call:
    """One ``do`` with the goals of one-goal ``plans``, under ``verb``."""
    return Call("do", (*(plan.args[0] for plan in plans), action(verb)))


def _then(a: Call, b: Call) -> Call:
    return Call("action_concat", (a, b))


SCENE = Call("scene", ())
BROWN_BOX = filters("box", "brown")
RED_IN_GREEN = _do("put", filters("block", "red"), filters("bowl", "green"))
BLUE_IN_YELLOW = _do("put", filters("block", "blue"), filters("bowl", "yellow"))
PINK_IN_RED = _do("put", filters("block", "pink"), filters("bowl", "red"))
STAR = filters("star")


def _left_of_star(box: Call, rel: str = "left") -> Call:
    return Call("relate", (box, STAR, relation(rel)))


REGRESSIONS: tuple[Paraphrase, ...] = (
    # generic head nouns
    Paraphrase(
        "generic nouns",
        "pack all the blue objects in the brown box",
        _do("pack", filters("blue", base=SCENE), BROWN_BOX),
    ),
    Paraphrase(
        "generic nouns",
        "pack all the blue and yellow objects in the brown box",
        _do("pack", _union(filters("blue", base=SCENE), filters("yellow", base=SCENE)), BROWN_BOX),
    ),
    Paraphrase(
        "generic nouns",
        "pack every red thing in the brown box",
        _do("pack", filters("red", base=SCENE), BROWN_BOX),
    ),
    Paraphrase(
        "generic nouns",
        "put each green item in the gray bowl",
        _do("put", filters("green", base=SCENE), filters("bowl", "gray")),
    ),
    Paraphrase("generic nouns", "pack everything in the brown box", _do("pack", SCENE, BROWN_BOX)),
    # verb synonyms and "pick (up) X and place it in Y"
    Paraphrase("verb synonyms", "pick up the red block and place it in the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "pick the star and place it in the brown box", _do("put", STAR, BROWN_BOX)),
    Paraphrase("verb synonyms", "pick up the red block and then put it in the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "pick the red block and set it in the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "pick up the red block and drop it into the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "pick the red block and then place it in the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "place the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "set the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "drop the red block into the green bowl", RED_IN_GREEN),
    Paraphrase("verb synonyms", "insert the red block into the green bowl", RED_IN_GREEN),
    Paraphrase(
        "verb synonyms",
        "slide the blue block into the red square",
        _do("push", filters("block", "blue"), filters("square", "red")),
    ),
    Paraphrase(
        "verb synonyms",
        "shove the blue block into the red square",
        _do("push", filters("block", "blue"), filters("square", "red")),
    ),
    Paraphrase(
        "verb synonyms",
        "sweep the blue blocks into the red square",
        _do("push", filters("block", "blue"), filters("square", "red")),
    ),
    # politeness and question frames, case, punctuation and spacing
    Paraphrase("politeness", "please put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("politeness", "can you put the red block in the green bowl?", RED_IN_GREEN),
    Paraphrase("politeness", "could you pack the star in the brown box", _do("pack", STAR, BROWN_BOX)),
    Paraphrase("politeness", "Would you put the red block in the green bowl, please?", RED_IN_GREEN),
    Paraphrase("politeness", "  PUT the Red Block   in the green bowl!! ", RED_IN_GREEN),
    # determiners and quantifiers
    Paraphrase("determiners", "put all red blocks in a green bowl", RED_IN_GREEN),
    Paraphrase("determiners", "put every red block in the green bowl", RED_IN_GREEN),
    Paraphrase("determiners", "put each red block in a green bowl", RED_IN_GREEN),
    Paraphrase(
        "determiners",
        "pack an orange block into the brown box",
        _do("pack", filters("block", "orange"), BROWN_BOX),
    ),
    Paraphrase(
        "determiners",
        "align the rope from the front left tip to the front right tip",
        _do(
            "align",
            filters("rope"),
            Call("obj_span", (filters("tip", "left", "front"), filters("tip", "right", "front"))),
            "to",
        ),
    ),
    # location phrases and relative clauses
    Paraphrase(
        "location phrases",
        "pack the star in the box on the right",
        _do("pack", STAR, filters("box", "right")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box on the left",
        _do("pack", STAR, filters("box", "brown", "left")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the box that is on the right",
        _do("pack", STAR, filters("box", "right")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the box to the right",
        _do("pack", STAR, filters("box", "right")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box that is left of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX)),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box which is right of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX, "right")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the box to the left of the star",
        _do("pack", STAR, _left_of_star(filters("box"))),
    ),
    Paraphrase(
        "location phrases",
        "pack the blue hexagon in the box to the left of the star",
        _do("pack", filters("hexagon", "blue"), _left_of_star(filters("box"))),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box that is to the right of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX, "right")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box on the left of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX)),
    ),
    Paraphrase("location phrases", "put the red block in the bowl that is green", RED_IN_GREEN),
    Paraphrase(  # like "middle of the stand": the part's filter on the stand
        "location phrases",
        "move the pink ring to the lighter brown side of the stand",
        _do("move", filters("ring", "pink"), filters("stand", "side", "brown", "lighter"), "to"),
    ),
    Paraphrase("location phrases", "put the red block in the bowl which is green", RED_IN_GREEN),
    # lists of three or more noun phrases
    Paraphrase(
        "lists",
        "pack the heart, the star and the flower into the brown box",
        _do("pack", _union(filters("heart"), STAR, filters("flower")), BROWN_BOX),
    ),
    Paraphrase(
        "lists",
        "pack the blue, red and green blocks into the brown box",
        _do(
            "pack",
            _union(filters("block", "blue"), filters("block", "red"), filters("block", "green")),
            BROWN_BOX,
        ),
    ),
    Paraphrase(
        "lists",
        "pack the heart, the star, the flower and the circle into the brown box",
        _do("pack", _union(filters("heart"), STAR, filters("flower"), filters("circle")), BROWN_BOX),
    ),
    # colour compounds before a singular noun describe one object that has both colours: one filter
    # chain, as if the colours were stacked (the template oracle's noun_phrase, "green and yellow
    # striped towel"); before a plural noun they are the union ("the black and white sneakers")
    Paraphrase(
        "colour compounds",
        "pack the black and white sneaker in the brown box",
        _do("pack", filters("sneaker", "white", "black"), BROWN_BOX),
    ),
    Paraphrase(
        "colour compounds",
        "pack the heart, the green and yellow striped towel and the star into the brown box",
        _do(
            "pack", _union(filters("heart"), filters("towel", "striped", "yellow", "green"), STAR), BROWN_BOX
        ),
    ),
    Paraphrase(
        "colour compounds",
        "pack the black and white sneakers in the brown box",
        _do("pack", _union(filters("sneaker", "black"), filters("sneaker", "white")), BROWN_BOX),
    ),
    # several goals under one verb: one do with two goals
    Paraphrase(
        "several goals",
        "put the red block in the green bowl and the blue block in the yellow bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "several goals",
        "put the red block in the green bowl, the blue block in the yellow bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "several goals",
        "place the red block in the green bowl and the blue block in the yellow bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "several goals",
        "pack the star in the brown box and the circle in the gray box",
        _do_goals(
            "pack", _do("pack", STAR, BROWN_BOX), _do("pack", filters("circle"), filters("box", "gray"))
        ),
    ),
    Paraphrase(
        "several goals",
        "push the blue block into the red square and the green block into the yellow square",
        _do_goals(
            "push",
            _do("push", filters("block", "blue"), filters("square", "red")),
            _do("push", filters("block", "green"), filters("square", "yellow")),
        ),
    ),
    Paraphrase(
        "several goals",
        "move the gray ring to the middle of the stand and the cyan ring to the lighter brown side",
        _do_goals(
            "move",
            _do("move", filters("ring", "gray"), filters("stand", "middle"), "to"),
            _do("move", filters("ring", "cyan"), filters("side", "brown", "lighter"), "to"),
        ),
    ),
    Paraphrase(
        "several goals",
        "put the red block in the green bowl and the blue block in the yellow bowl, then push the green "
        "block into the red square",
        _then(
            _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW),
            _do("push", filters("block", "green"), filters("square", "red")),
        ),
    ),
    # three goals under one verb: one do with three goals, like the two-goal case
    Paraphrase(
        "three goals",
        "put the red block in the green bowl, the blue block in the yellow bowl and the pink block in the red bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW, PINK_IN_RED),
    ),
    Paraphrase(
        "three goals",
        "put the red block in the green bowl, the blue block in the yellow bowl, and the pink block in the red "
        "bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW, PINK_IN_RED),
    ),
    Paraphrase(
        "three goals",
        "put the red block in the green bowl, the blue block in the yellow bowl, the pink block in the red bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW, PINK_IN_RED),
    ),
    Paraphrase(
        "three goals",
        "put the red block in the green bowl and the blue block in the yellow bowl and the pink block in the "
        "red bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW, PINK_IN_RED),
    ),
    Paraphrase(
        "three goals",
        "place the red block in the green bowl, the blue block in the yellow bowl and the pink block in the red "
        "bowl",
        _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW, PINK_IN_RED),
    ),
    Paraphrase(
        "three goals",
        "pack the star in the brown box, the circle in the gray box and the heart in the brown box",
        _do_goals(
            "pack",
            _do("pack", STAR, BROWN_BOX),
            _do("pack", filters("circle"), filters("box", "gray")),
            _do("pack", filters("heart"), BROWN_BOX),
        ),
    ),
    Paraphrase(
        "three goals",
        "push the blue block into the red square, the green block into the yellow square and the red block "
        "into the blue square",
        _do_goals(
            "push",
            _do("push", filters("block", "blue"), filters("square", "red")),
            _do("push", filters("block", "green"), filters("square", "yellow")),
            _do("push", filters("block", "red"), filters("square", "blue")),
        ),
    ),
    Paraphrase(
        "three goals",
        "move the gray ring to the middle of the stand, the cyan ring to the lighter brown side and the blue "
        "ring to the darker brown side",
        _do_goals(
            "move",
            _do("move", filters("ring", "gray"), filters("stand", "middle"), "to"),
            _do("move", filters("ring", "cyan"), filters("side", "brown", "lighter"), "to"),
            _do("move", filters("ring", "blue"), filters("side", "brown", "darker"), "to"),
        ),
    ),
    Paraphrase(
        "three goals",
        "put the red block in the green bowl, the blue block in the yellow bowl and the pink block in the red "
        "bowl, then push the green block into the red square",
        _then(
            _do_goals("put", RED_IN_GREEN, BLUE_IN_YELLOW, PINK_IN_RED),
            _do("push", filters("block", "green"), filters("square", "red")),
        ),
    ),
    # discourse openers before an instruction vanish
    Paraphrase("openers", "now pack the heart in the brown box", _do("pack", filters("heart"), BROWN_BOX)),
    Paraphrase("openers", "okay put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("openers", "Ok, put the red block in the green bowl.", RED_IN_GREEN),
    Paraphrase("openers", "go ahead and put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("openers", "I want you to put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("openers", "i would like you to put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("openers", "let's put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("openers", "lets put the red block in the green bowl", RED_IN_GREEN),
    Paraphrase("openers", "okay, now could you put the red block in the green bowl?", RED_IN_GREEN),
    Paraphrase(
        "openers",
        "go ahead and pick up the red block and place it in the green bowl, then put the blue block in the "
        "yellow bowl",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    # an unknown verb before "and put it in Y" is the pick verb of a pick-and-place (a put)
    Paraphrase("pick verbs", "grab the star and put it in the brown box", _do("put", STAR, BROWN_BOX)),
    Paraphrase("pick verbs", "take the red block and place it in the green bowl", RED_IN_GREEN),
    Paraphrase("pick verbs", "pick up all the red blocks and put them in the green bowl", RED_IN_GREEN),
    Paraphrase("pick verbs", "grab all the red blocks and then place them in the green bowl", RED_IN_GREEN),
    Paraphrase("pick verbs", "lift the red block and then put it into the green bowl", RED_IN_GREEN),
    Paraphrase(
        "pick verbs",
        "could you grab the hexagon and set it in the brown box?",
        _do("put", filters("hexagon"), BROWN_BOX),
    ),
    Paraphrase(
        "pick verbs",
        "grab the star and put it in the brown box, then take the circle and place it in the brown box",
        _then(_do("put", STAR, BROWN_BOX), _do("put", filters("circle"), BROWN_BOX)),
    ),
    # sequences
    Paraphrase(
        "sequences",
        "put the red block in the green bowl, then put the blue block in the yellow bowl",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "sequences",
        "put the red block in the green bowl then put the blue block in the yellow bowl",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "sequences",
        "first put the red block in the green bowl, then put the blue block in the yellow bowl",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "sequences",
        "put the red block in the green bowl and put the blue block in the yellow bowl",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(  # the goal phrase is shared by both clauses
        "sequences",
        "put the red block and then put the blue block in the green bowl",
        _then(RED_IN_GREEN, _do("put", filters("block", "blue"), filters("bowl", "green"))),
    ),
    Paraphrase(
        "sequences",
        "put the red block in the green bowl and after that put the blue block in the yellow bowl",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    Paraphrase(
        "sequences",
        "Put the red block in the green bowl. After that, put the blue block in the yellow bowl.",
        _then(RED_IN_GREEN, BLUE_IN_YELLOW),
    ),
    # issue 27: "on" a container is "in" it (the program "in" gives, which put-blocks-in-bowls trains)
    Paraphrase("on a container", "put the red block on the green bowl", RED_IN_GREEN),
    Paraphrase("on a container", "put the red block onto the green bowl", RED_IN_GREEN),
    Paraphrase("on a container", "put the red block on top of the green bowl", RED_IN_GREEN),
    Paraphrase("on a container", "put the red block inside the green bowl", RED_IN_GREEN),
    Paraphrase("on a container", "put the red block inside of the green bowl", RED_IN_GREEN),
    Paraphrase("on a container", "pick up the red block and put it on the green bowl", RED_IN_GREEN),
    Paraphrase("on a container", "pack the star on the brown box", _do("pack", STAR, BROWN_BOX)),
    Paraphrase(
        "on a container",
        "push the blue blocks onto the red square",
        _do("push", filters("block", "blue"), filters("square", "red")),
    ),
    # issue 27: multi-word spatial phrases, as goals (the relation of goal) and as relatives (relate)
    Paraphrase(
        "spatial phrases",
        "put the red block to the left of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "left"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block on the right of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "right"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block left of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "left"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block on the left of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "left"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block to the right of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "right"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block right of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "right"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block in front of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "front"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block behind the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "back"),
    ),
    Paraphrase(
        "spatial phrases",
        "put the red block in back of the green bowl",
        _do("put", filters("block", "red"), filters("bowl", "green"), "back"),
    ),
    Paraphrase(
        "spatial phrases",
        "pack the star in the brown box in front of the circle",
        _do("pack", STAR, Call("relate", (BROWN_BOX, filters("circle"), relation("front")))),
    ),
    Paraphrase(
        "spatial phrases",
        "pack the star in the brown box behind the circle",
        _do("pack", STAR, Call("relate", (BROWN_BOX, filters("circle"), relation("back")))),
    ),
    Paraphrase(
        "spatial phrases",
        "pack the star in the brown box in back of the circle",
        _do("pack", STAR, Call("relate", (BROWN_BOX, filters("circle"), relation("back")))),
    ),
    # issue 27: synonyms of the benchmark's nouns (and a spelling) carry the benchmark's concept
    Paraphrase("noun synonyms", "put the red cube in the green bowl", RED_IN_GREEN),
    Paraphrase("noun synonyms", "put the red cubes on the green bowl", RED_IN_GREEN),
    Paraphrase(
        "noun synonyms",
        "put the grey block in the green bowl",
        _do("put", filters("block", "gray"), filters("bowl", "green")),
    ),
    Paraphrase(
        "noun synonyms",
        "push the blue blocks into the red zone",
        _do("push", filters("block", "blue"), filters("square", "red")),
    ),
    Paraphrase("noun synonyms", "pack the frying pan in the brown box", _do("pack", filters("frypan"), BROWN_BOX)),
    Paraphrase(
        "noun synonyms",
        "pack the rhino figurine in the brown box",
        _do("pack", filters("figure", "rhino"), BROWN_BOX),
    ),
    # issue 27: "that's", "all of"
    Paraphrase("location phrases", "put the red block in the bowl that's green", RED_IN_GREEN),
    Paraphrase("location phrases", "put the red block in the bowl which's green", RED_IN_GREEN),
    Paraphrase("location phrases", "put the red blocks in the bowls that are green", RED_IN_GREEN),
    Paraphrase("location phrases", "put the red block in the bowl which are green", RED_IN_GREEN),
    Paraphrase(
        "location phrases",
        "pack the star in the box that's on the right",
        _do("pack", STAR, filters("box", "right")),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box which's left of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX)),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown boxes that are left of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX)),
    ),
    Paraphrase(
        "location phrases",
        "pack the star in the brown box which are left of the star",
        _do("pack", STAR, _left_of_star(BROWN_BOX)),
    ),
    Paraphrase("determiners", "put all of the red blocks in the green bowl", RED_IN_GREEN),
    Paraphrase("determiners", "put each of the red blocks in the green bowl", RED_IN_GREEN),
    Paraphrase("determiners", "put one red block in the green bowl", RED_IN_GREEN),
    Paraphrase(  # "one" as a pronoun is a generic head noun, like "thing" (it was bootstrapped as a noun)
        "generic nouns",
        "put the red block in the green bowl and the blue one in the yellow bowl",
        _do_goals("put", RED_IN_GREEN, _do("put", filters("blue", base=SCENE), filters("bowl", "yellow"))),
    ),
    Paraphrase(
        "generic nouns", "pack the blue ones in the brown box", _do("pack", filters("blue", base=SCENE), BROWN_BOX)
    ),
)
"""The issue's failing examples (and close variants), each with its program."""


# --- rewrites of template sentences that keep the program ------------------------------------------

Rewrite = Callable[[str, random.Random], "str | None"]
"""A rewrite of a template sentence that keeps its program (synonyms map to the same constant)."""


def _politeness(text: str, rng: random.Random) -> str:
    frame = rng.choice(
        ["please {}", "{} please", "can you {}?", "could you {}?", "would you {}, please?", "please, {}."]
    )
    return frame.format(text)


def _case_punctuation(text: str, rng: random.Random) -> str:
    style = rng.randrange(4)
    if style == 0:
        text = text.upper()
    elif style == 1:
        text = text.capitalize() + "."
    elif style == 2:
        text = " ".join(w.title() if rng.random() < 0.5 else w for w in text.split()) + "!"
    else:
        text = "  " + "   ".join(text.split()) + " ;"
    return text


_DETERMINERS = (
    ("pack all the ", "pack all "),
    ("put the ", "put all "),
    ("in a ", "in the "),
    ("put the ", "put every "),
)


def _determiners(text: str, rng: random.Random) -> str | None:
    options = [(a, b) for a, b in _DETERMINERS if a in text]
    if not options:
        return None
    a, b = rng.choice(options)
    return text.replace(a, b, 1)


_SYNONYMS = {"put": ("place", "set", "drop", "insert"), "push": ("slide", "shove", "sweep")}


def _synonyms(text: str, rng: random.Random) -> str | None:
    verb, rest = text.split(" ", 1)
    if verb not in _SYNONYMS:
        return None
    if verb == "put" and rng.random() < 0.4:
        pick, _, goal = rest.partition(" in ")
        return f"{rng.choice(['pick up', 'pick'])} {pick} and {rng.choice(['place', 'put'])} it in {goal}"
    return f"{rng.choice(_SYNONYMS[verb])} {rest}"


def _location(text: str, rng: random.Random) -> str | None:
    for rel in ("left of", "right of"):
        if f" box {rel} " in text:
            frame = rng.choice(["that is {}", "which is {}", "to the {}", "that is to the {}"])
            return text.replace(f" box {rel} ", f" box {frame.format(rel)} ", 1)
    for loc in ("left", "right"):
        for noun in ("brown box", "square"):
            if f" the {loc} {noun}" in text:
                return text.replace(f" the {loc} {noun}", f" the {noun} on the {loc}", 1)
    words = text.split()
    if (
        len(words) >= 3
        and words[-1] in ("box", "bowl", "square")
        and words[-3] == "the"
        and words[-2] != "brown"
    ):
        frame = rng.choice(["that is", "which is"])
        return " ".join([*words[:-2], words[-1], frame, words[-2]])
    return None


_OPENERS = (
    "now {}",
    "okay {}",
    "ok, {}",
    "okay, now {}",
    "go ahead and {}",
    "i want you to {}",
    "i would like you to {}",
    "let's {}",
    "lets {}",
    "ok now {}",
)


def _openers(text: str, rng: random.Random) -> str:
    return rng.choice(_OPENERS).format(text)


_CONTAINERS = ("box", "bowl", "square")  # the benchmark's containers (holes and the stand are not)
_ONTO = ("on", "onto", "on top of", "inside")


def _on_container(text: str, rng: random.Random) -> str | None:
    """The goal's "in"/"into" before a container said as "on" ("put X on the green bowl")."""
    found = list(re.finditer(r" (?:in|into) (the|a) ", text))
    if not found:
        return None
    last = found[-1]
    tail = text[last.end() :].split()
    if not (tail[-1] in _CONTAINERS or "box" in tail):  # "in the brown box left of the star"
        return None
    return f"{text[: last.start()]} {rng.choice(_ONTO)} {last.group(1)} {text[last.end() :]}"


_NOUN_SYNONYMS = {"block": "cube", "blocks": "cubes", "gray": "grey", "frypan": "frying pan", "figure": "figurine"}


def _noun_synonyms(text: str, rng: random.Random) -> str | None:
    """Benchmark nouns said with their synonyms: cube(s), grey, frying pan, figurine, and a pushing
    task's final "square" (a zone; in other tasks a square is a kitting shape) as "zone"."""
    words = text.split()
    out = [_NOUN_SYNONYMS.get(w, w) if rng.random() < 0.8 else w for w in words]
    if words[0] == "push" and words[-1] == "square":
        out[-1] = "zone"
    return " ".join(out) if out != words else None


FAMILIES: dict[str, Rewrite] = {
    "politeness": _politeness,
    "case and punctuation": _case_punctuation,
    "determiners": _determiners,
    "verb synonyms": _synonyms,
    "location phrases": _location,
    "openers": _openers,
    "on a container": _on_container,
    "noun synonyms": _noun_synonyms,
}


def _rename(node: Call, old: str, new: str) -> Call:
    """``node`` with the concept ``old`` renamed ``new``."""
    args = tuple(
        _rename(a, old, new) if isinstance(a, Call) else (concept(new) if a == concept(old) else a)
        for a in node.args
    )
    return Call(node.op, args)


_VERB2 = ("pack", "push", "put", "move")  # the verbs with a two-goal sense
_BROWN_BOX_ENDS = (" into the brown box", " in the brown box")
# nonce words no lexicon has ("cube" and "zone" became synonyms of block and square in issue 27)
_NONCES = (("box", "crate"), ("bowl", "dish"), ("block", "brick"), ("square", "patch"), ("box", "container"))


def _single_goal_by_verb(sentences: list[TemplateSentence]) -> dict[str, list[TemplateSentence]]:
    """Single-goal template sentences of the verbs with a several-goal sense, by verb."""
    by_verb: dict[str, list[TemplateSentence]] = {}
    for s in sentences:
        verb = s.text.split(" ", 1)[0]
        if verb in _VERB2 and len(s.program.args) == 2:
            by_verb.setdefault(verb, []).append(s)
    return by_verb


def _several_goals(sentences: list[TemplateSentence], rng: random.Random, n: int) -> Iterator[Paraphrase]:
    """ "V A in B and C in D": two single-goal template sentences with one verb, one ``do``."""
    by_verb = _single_goal_by_verb(sentences)
    verbs = sorted(by_verb)
    for i in range(n):
        verb = verbs[i % len(verbs)]
        a, b = rng.sample(by_verb[verb], 2)
        text = f"{a.text}{rng.choice([' and', ',', ', and'])} {b.text.split(' ', 1)[1]}"
        yield Paraphrase(
            "several goals",
            text,
            Call("do", (a.program.args[0], b.program.args[0], action(verb))),
            (a.task, b.task),
        )


_UNSEEN = vocabulary.test_only_words() | {"ring"}  # words no lexicon may have ("ring": by design)
_MAX_UNSEEN = 6  # ParserConfig.max_novel_words: more unknown words are not bootstrapped


def _unseen_count(*texts: str) -> int:
    """How many words of ``texts`` (plural or not) are test-split words, unknown to the lexicon."""
    return sum(w in _UNSEEN or w.removesuffix("s") in _UNSEEN for t in texts for w in t.lower().split())


def _three_goals(sentences: list[TemplateSentence], rng: random.Random, n: int) -> Iterator[Paraphrase]:
    """ "V A in B, C in D and E in F": three single-goal template sentences with one verb, one ``do``."""
    by_verb = _single_goal_by_verb(sentences)
    verbs = sorted(by_verb)
    for i in range(n):
        verb = verbs[i % len(verbs)]
        a, b, c = rng.sample(by_verb[verb], 3)
        while _unseen_count(a.text, b.text, c.text) > _MAX_UNSEEN:  # the parser's bootstrapping limit
            a, b, c = rng.sample(by_verb[verb], 3)
        frame = rng.choice(["{}, {} and {}", "{}, {}, and {}", "{}, {}, {}", "{} and {} and {}"])
        text = frame.format(a.text, b.text.split(" ", 1)[1], c.text.split(" ", 1)[1])
        goals = (a.program.args[0], b.program.args[0], c.program.args[0])
        yield Paraphrase("three goals", text, Call("do", (*goals, action(verb))), (a.task, b.task, c.task))


PICK_VERBS = ("grab", "take", "lift", "fetch", "grasp")  # none is a lexicon word
_PLACE_IT = ("put it", "place it", "set it", "drop it", "then put it", "then place it")
_PLURAL = {"all", "blocks", "objects", "every", "each"}  # "grab all the red blocks and put them in ..."


def _pick_verbs(sentences: list[TemplateSentence], rng: random.Random, n: int) -> Iterator[Paraphrase]:
    """ "grab X and put it in Y": a single-object template sentence with an "in" goal as a
    pick-and-place whose pick verb no lexicon has; the action is the place verb's (put)."""
    singular = [
        s
        for s in sentences
        if len(s.program.args) == 2
        and s.program.args[0].args[2] == relation("in")  # type: ignore[union-attr]
        and "pile" not in s.text.split()  # piles are pushed, not picked
    ]
    order = singular[:]
    rng.shuffle(order)
    for s in order[:n]:
        pick, prep, goal = re.split(r" (in|into) ", s.text.split(" ", 1)[1], maxsplit=1)
        frame = rng.choice(["{}", "{}", "could you {}?", "please {}"])
        place = rng.choice(_PLACE_IT)
        if _PLURAL & set(pick.split()):
            place = place.replace(" it", " them")
        text = frame.format(f"{rng.choice(PICK_VERBS)} {pick} and {place} {prep} {goal}")
        target = s.program.args[0]
        assert isinstance(target, Call)
        yield Paraphrase("pick verbs", text, Call("do", (target, action("put"))), (s.task,))


def _lists(sentences: list[TemplateSentence], rng: random.Random, n: int) -> Iterator[Paraphrase]:
    """ "pack A, B and C into the brown box": three noun phrases of packing sentences, one union."""
    packs = [s for s in sentences if s.text.startswith("pack ") and s.text.endswith(_BROWN_BOX_ENDS)]
    for _ in range(n):
        chosen = rng.sample(packs, rng.choice((3, 3, 4)))
        nps = [s.text.removeprefix("pack ").rsplit(" in", 1)[0] for s in chosen]
        picks = [s.program.args[0].args[0] for s in chosen]
        assert all(isinstance(x, Call) for x in picks)
        comma = rng.choice((",", ""))
        text = f"pack {', '.join(nps[:-1])}{comma} and {nps[-1]} into the brown box"
        goal = Call("goal", (_union(*picks), BROWN_BOX, relation("in")))  # type: ignore[arg-type]
        yield Paraphrase("lists", text, Call("do", (goal, action("pack"))), tuple(s.task for s in chosen))


def _unseen_words(sentences: list[TemplateSentence], rng: random.Random, n: int) -> Iterator[Paraphrase]:
    """Template sentences with a scene noun replaced by a word no lexicon has, in an everyday frame."""
    order = sentences[:]
    rng.shuffle(order)
    made = 0
    for s in order:
        old, new = rng.choice(_NONCES)
        if f" {old} " not in f" {s.text} " or made == n:
            continue
        text = " ".join(new if w == old else w for w in s.text.split())
        frame = rng.choice(["{}", "please {}", "could you {}?", "{}.", "can you {}?"])
        yield Paraphrase("unseen words", frame.format(text), _rename(s.program, old, new), (s.task,))
        made += 1


def paraphrase_set(seed: int = 0, per_family: int = 70) -> list[Paraphrase]:
    """Rewrites of template sentences (train and test split), ``per_family`` per family."""
    rng = random.Random(seed)
    sentences = [*covering_sentences("train"), *covering_sentences("test")]
    out: list[Paraphrase] = []
    seen: set[str] = set()
    for family, rewrite in FAMILIES.items():
        order = sentences[:]
        rng.shuffle(order)
        made = 0
        for sentence in order:
            text = rewrite(sentence.text, rng)
            if text is None:
                continue
            if text in seen:
                continue
            seen.add(text)
            out.append(Paraphrase(family, text, sentence.program, (sentence.task,)))
            made += 1
            if made == per_family:
                break
    seq_rng = random.Random(seed + 1)
    for _ in range(per_family):
        a, b = seq_rng.sample(sentences, 2)
        frame = seq_rng.choice(
            ["{} then {}", "{}, then {}", "first {}, then {}", "{} and after that {}", "{}. then {}"]
        )
        out.append(
            Paraphrase(
                "sequences", frame.format(a.text, b.text), _then(a.program, b.program), (a.task, b.task)
            )
        )
    for family in (_several_goals, _lists, _unseen_words, _three_goals, _pick_verbs):
        out.extend(family(sentences, random.Random(seed + 2), per_family // 2))
    return out


def all_paraphrases() -> Iterator[Paraphrase]:
    """The regressions, then the generated paraphrase set."""
    yield from REGRESSIONS
    yield from paraphrase_set()
