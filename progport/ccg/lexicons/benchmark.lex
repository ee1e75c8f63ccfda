# progport benchmark lexicon: every instruction template of the 16 benchmark tasks
# (progport/tasks/instructions.py) with the train-split vocabulary of progport/core/vocabulary.py.
#
# It contains no word that occurs only in test-split names (orange, purple, pink, white, letters
# E/L/M, ring, hexagon, heart, hammer, lion, ...): those reach the parser through syntactic
# bootstrapping. "ring" (towers-of-hanoi) is bootstrapped in every split, by design.
#
# Program conventions (docs/lexicon.md):
#   * concept names are the (singular) words; a multi-word name is one filter per word, the head
#     noun innermost: "toy school bus" -> filter(filter(filter(scene(), bus), school), toy);
#   * "the", "a"/"an" (article), "all", "pile of", "objects", "with", "from", "of" carry no concept;
#     generic head nouns ("the blue objects", "every thing") are scene();
#   * "and" (or a comma) between noun phrases is obj_union, and so is it between modifiers of a
#     plural noun ("the black and white sneakers": black ones and white ones); before a singular noun
#     the modifiers hold of one object, like stacked ones: "the black and white sneaker" is
#     filter(filter(filter(scene(), sneaker), white), black), as "the black white sneaker" would be
#     (the rules coordination and intersection, progport/ccg/rules.py); "and", "then", "and then"
#     between clauses are action_concat; "V A in B and C in D" is one do with two goals,
#     "V A in B, C in D and E in F" one with three;
#   * the action constant is the verb (in "pick X and place it in Y" the place verb's, put);
#     "in"/"into" -> relation in, "to" -> relation to;
#   * "left of X" / "right of X" -> relate(<box>, X, left|right), nested relative phrases branch right;
#   * align's "from A to B" has the place target obj_span(A, B) (A, B and the region between them)
#     with relation to.

# --- primitive categories and their semantic types ---------------------------------------------
category S    : Plan              # an instruction
category NP   : Object            # a noun phrase with a determiner: "the brown box"
# a nominal: "brown box", "letter R shape"; [num]: it has a number, N[sg] or N[pl], which the parser
# reads off the head noun's surface form ("sneaker", "sneakers") and a modifier N/N passes on
category N[num] : Object
category NR   : Object            # a nominal with a relative phrase: "brown box left of the star"
category PP   : Object -> Goal    # a goal phrase, waiting for the object to move: "into the brown box"
category PPF  : Object            # align's "from" phrase: "from front left tip"
category PPOF : Object            # an "of" phrase: "of the stand", "of the star"
# two goals under one verb, "the red block in the green bowl and the blue block in the yellow bowl":
# it hands the verb's two objects and two goal phrases to the verb's do-builder
category GOALS : (Object -> (Object -> Goal) -> Object -> (Object -> Goal) -> Plan) -> Plan
# three goals, "the red block in the green bowl, the blue block in the yellow bowl and ...": the same
# with three objects and goal phrases (a meaning's type fixes how many, so each count is a category)
category GOALS3 : (Object -> (Object -> Goal) -> Object -> (Object -> Goal) -> Object -> (Object -> Goal) -> Plan) -> Plan
# the place half of a pick-and-place, "and place it in the brown box": it waits for the picked object
category PLACE : Object -> Plan

# --- families: sense templates; $WORD is the entry's word (or the constant in parentheses) -----
family noun       := N : filter(scene(), $WORD)
family adj        := N/N : lambda x. filter(x, $WORD)
family part       := N[sg]/PPOF : lambda x. filter(x, $WORD)   # "the middle of the stand": one part
family relational := (NR\N)/PPOF : lambda r. lambda x. relate(x, r, $WORD)
family verb       := (S/PP)/NP : lambda o. lambda g. do(g(o), $WORD)
family prep       := PP/NP : lambda p. lambda o. goal(o, p, $WORD)
family verb2      := S/GOALS : lambda c. c(lambda a. lambda p. lambda b. lambda q. do(p(a), q(b), $WORD))
family verb3      := S/GOALS3 : lambda c. c(lambda a. lambda p. lambda b. lambda q. lambda d. lambda r. do(p(a), q(b), r(d), $WORD))

# --- function words ---------------------------------------------------------------------------
the := NP/N : lambda x. x
the := NP/NR : lambda x. x
a, an := NP/N : lambda x. x
a := adj @ 0.5                    # the letter A ("letter A shape"); the article is preferred
of := PPOF/NP : lambda x. x
from := PPF/N : lambda x. x
from := PPF/NP : lambda x. x      # "from the front left tip to the front right tip"
to := prep
to := (PP\PPF)/N : lambda b. lambda a. lambda o. goal(o, obj_span(a, b), to)
to := (PP\PPF)/NP : lambda b. lambda a. lambda o. goal(o, obj_span(a, b), to)
in := prep
into := prep(in)
# "on" a container is "in" it (the paper's DSL has an On relation, but no benchmark goal and no
# trained model uses one): "put the red block on the green bowl" = "... in the green bowl"
on, onto, inside, "inside of", "on top of" := prep(in)
# goal phrases of the spatial relations the executor computes (progport.dsl.spatial.RELATIONS):
# "put the red block to the left of the green bowl" -> goal(<block>, <bowl>, left)
"to the left of", "on the left of", "left of" := prep(left)
"to the right of", "on the right of", "right of" := prep(right)
"in front of" := prep(front)
behind, "in back of" := prep(back)
all, with, object := empty        # "all the ...", "spatula with red head", "dog statue objects"
object, thing, item := N : scene() @ 0.5  # generic head nouns: "the blue objects", "every thing"
one := N : scene() @ 0.5                  # "the red one", "the blue ones" (a pronoun)
one := NP/N : lambda x. x                 # "put one red block in ...": a determiner, like "a"
everything := NP : scene()                # "pack everything in the brown box"
all, every, each := NP/N : lambda x. x    # quantifiers without "the": "all red blocks"
please, first, "can you", "could you", "would you" := empty   # politeness, "first ..., then ..."
# discourse openers ("let's" is the tokens "let" "s"): "now pack ...", "ok, put ...", "go ahead and put ..."
now, okay, ok, "go ahead and", "i want you to", "i would like you to", "let s", lets := empty
then, "and after that", "after that" := conj : action_concat  # ", then" (the comma vanishes)
"pile of" := empty
"all of", "each of" := empty     # "put all of the red blocks in the green bowl"
and := conj : obj_union
and := conj : action_concat        # clauses: "put A in B and put C in D" (a sequence, like "and then")
# lists: a comma between words is a token, a conjunction like "and" ("the heart, the star and the
# flower", "the blue, red and green blocks") or else nothing ("please, put ...", "..., then ...")
"," := conj : obj_union
"," := empty @ 0.5
"and then" := conj : action_concat
# several goals under one verb: "put A in B and C in D" -> do(goal(A, B, in), goal(C, D, in), put)
and, "," := (((GOALS\NP)\PP)/PP)/NP : lambda c. lambda q. lambda p. lambda a. lambda k. k(a, p, c, q)
# three: "put A in B, C in D and E in F" -> do(goal(A, B, in), goal(C, D, in), goal(E, F, in), put);
# the comma (or "and") before two goals adds a third
and, "," := ((GOALS3\NP)\PP)/GOALS : lambda g. lambda p. lambda a. lambda k. g(lambda c. lambda q. lambda e. lambda r. k(a, p, c, q, e, r))

# --- location phrases after the noun: "the box on the right", "the box that is green",
# --- "the box which is / to the left of the star" --------------------------------------------
# places are rival properties: "the boxes on the left and right" are the left ones and the right ones
"on the", "to the" := (NR\N)/(N[pl]/N[pl]) : lambda a. lambda x. a(x)
# after "is" a predicate holds of one object, after "are" of each: "the box that is black and white"
# is one box with both colours, "the boxes that are black and white" the black ones and the white ones
"that is", "which is", "that s", "which s" := (NR\N)/(N[sg]/N[sg]) : lambda a. lambda x. a(x)  # "that's green"
"that are", "which are" := (NR\N)/(N[pl]/N[pl]) : lambda a. lambda x. a(x)
"to the", "on the" := ((NR\N)/PPOF)/((NR\N)/PPOF) : lambda r. r
"that is", "which is" := (NR\N)/(NR\N) : lambda r. r   # "that is on the right", "which is left of X"
"that s", "which s", "that are", "which are" := (NR\N)/(NR\N) : lambda r. r
# "the box in front of the star", "the box behind the star" (like "left of the star")
"in front" := relational(front)
behind := (NR\N)/NP : lambda r. lambda x. relate(x, r, back)
"in back" := relational(back)

# --- verbs ------------------------------------------------------------------------------------
pack, push, put, move, align := verb
place, set, drop, insert := verb(put)      # pick-and-place synonyms
pack, push, put, move := verb2             # "put A in B and C in D": two goals, one verb
place := verb2(put)
pack, push, put, move := verb3             # "put A in B, C in D and E in F": three goals
place := verb3(put)
slide, shove, sweep := verb(push)
# "pick (up) X and place it in Y": one pick-and-place whose action is the place verb's; the pick
# verb only hands its object over, so an unknown verb there ("grab X and put it in Y") is
# bootstrapped as a pick verb and the instruction is still a put
pick, "pick up" := (S/PLACE)/NP : lambda o. lambda k. k(o)
"and place it", "and put it", "and set it", "and drop it", "and then place it", "and then put it" := PLACE/PP : lambda g. lambda o. do(g(o), put)
"and place them", "and put them", "and set them", "and drop them", "and then place them", "and then put them" := PLACE/PP : lambda g. lambda o. do(g(o), put)

# --- colours (train split) and other properties -----------------------------------------------
blue, red, green, yellow, brown, gray, cyan := adj
black, striped, lighter, darker := adj
grey := adj(gray)                 # the British spelling

# --- spatial words ----------------------------------------------------------------------------
left, right, middle, front, back := adj
left, right := relational
middle := part
"side of" := N[sg]/NP : lambda x. filter(x, side)   # "the lighter brown side of the stand" (a phrase:
                                                    # no bootstrapping prior changes)

# --- scene parts ------------------------------------------------------------------------------
block, box, bowl, square, hole, rope, tip, corner, side, stand := noun

# --- kitting shapes (train split): heads, and modifiers of "hole" --------------------------------
letter, r, t, g, v := adj
shape, triangle, square, plus, diamond, pentagon, rectangle, flower, star, circle := adj
shape, triangle, plus, diamond, pentagon, rectangle, flower, star, circle := noun

# --- household objects (train split): modifiers, then head nouns -------------------------------
alarm, toy, school, dog, porcelain, silver, crayon, office, depot, magnifying, honey, can := adj
hard, spatula, rhino, bull, mario, nintendo, butterfinger, c := adj
clock, bus, statue, frypan, cup, tape, glass, dipper, opener, tablet, drive, scissors := noun
head, figure, fedora, sandal, towel, cartridge, chocolate, clamp, flashlight := noun
toy := noun                       # head noun of the test-split "unicorn toy"

# --- synonyms of the benchmark's nouns, only where the meaning is certain (docs/lexicon.md) --------
cube := noun(block)               # every block of the benchmark is a cube
zone := noun(square)              # the square zones of the pushing tasks
figurine := noun(figure)
"frying pan" := noun(frypan)
