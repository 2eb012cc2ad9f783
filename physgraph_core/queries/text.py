"""Task-query text: normalisation, verbs and the words that position a part."""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np

from ..grid_words import ORDINALS

Similarities = Callable[[list[str], list[str]], np.ndarray]

EXACT = 10.0
MIN_SCORE = 0.55
POSITION_WORDS = {"top", "bottom", "middle", "centre", "left", "right", *ORDINALS}
SYNONYMS = {
    "upper": "top", "uppermost": "top", "topmost": "top", "highest": "top", "first": "top",
    "lower": "bottom", "lowest": "bottom", "bottommost": "bottom", "last": "bottom",
    "center": "centre", "central": "centre", "leftmost": "left", "rightmost": "right",
    "fridge": "fridge", "refrigerator": "fridge", "cupboard": "cabinet",
    "grab": "grasp", "twist": "turn", "rotate": "turn",
}
# verb -> the part labels it acts on ("object": the whole object)
VERB_TARGETS: dict[str, tuple[str, ...]] = {
    "open": ("door", "drawer", "lid", "cap"),
    "close": ("door", "drawer", "lid", "cap"),
    "shut": ("door", "drawer", "lid", "cap"),
    "turn": ("knob", "cap", "lid", "dial"),
    "grasp": ("handle", "knob"),
    "hold": ("handle",),
    "pull": ("handle", "drawer", "door"),
    "push": ("door", "drawer", "button"),
    "press": ("button", "switch"),
    "pick up": ("object",),
    "lift": ("object",),
    "take": ("object",),
    "carry": ("object",),
    "move": ("object",),
    "heat": ("object",),
    "cook": ("object",),
    "bake": ("object",),
    "microwave": ("object",),
    "throw": ("object",),
    "drop": ("object",),
    "toss": ("object",),
}
MOVERS = ("door", "drawer", "lid", "cap")
CONTROLS = ("handle", "knob", "button", "switch", "dial")



def normalise(text: str) -> str:
    """Lower case, ``_``/``-`` to spaces, punctuation dropped, synonyms mapped."""
    t = text.lower().replace("_", " ").replace("-", " ")
    t = re.sub(r"[^\w\s]", " ", t)
    words = [SYNONYMS.get(w, w) for w in t.split()]
    return " ".join(words)


def split_verb(phrase: str) -> tuple[str, str]:
    """(verb or "", the rest without a leading "the") of a normalised phrase."""
    verb = ""
    for v in sorted(VERB_TARGETS, key=len, reverse=True):
        if phrase == v or phrase.startswith(v + " "):
            verb, phrase = v, phrase[len(v):].strip()
            break
    if phrase.startswith("the "):
        phrase = phrase[4:]
    return verb, phrase


def escape_label(text: str) -> str:
    """A label safe to print: printable ASCII as is, anything else JSON-escaped."""
    if text.isascii() and text.isprintable():
        return text
    import json

    return json.dumps(text, ensure_ascii=True)[1:-1]


def label_words(label: str) -> str:
    return " ".join(normalise(label).split())
