"""One cleaning of every label a graph carries, whatever wrote it (GT files, detectors,
reasoners, LLM answers): no control characters, no unpaired surrogates, bounded length.

A NUL in a label crashed the MuJoCo export, a BEL made MJCF that is not XML and an unpaired
surrogate crashed the viewer, each after the graph was written. The graph types clean
their text fields as they are built (``types.py``), and the JSON Schema states the same
rule (``TEXT_PATTERN``, ``MAX_TEXT_LEN``), so a file that breaks it is refused on reading.
"""

from __future__ import annotations

import re

MAX_TEXT_LEN = 200  # characters: a label, part name, relation or material name
# C0 controls, DEL and C1 controls; surrogates (U+D800-U+DFFF) only exist unpaired in a str
_BAD = re.compile("[\x00-\x1f\x7f-\x9f\ud800-\udfff]+")
# the same rule for the JSON Schema (Python's re reads \\uXXXX in a pattern)
TEXT_PATTERN = "^[^\\u0000-\\u001f\\u007f-\\u009f\\ud800-\\udfff]*$"


def clean_text(value: object, max_len: int = MAX_TEXT_LEN) -> str:
    """``value`` as a label: control characters and unpaired surrogates become spaces,
    runs of white space one space, no leading or trailing space, at most ``max_len``."""
    text = value if isinstance(value, str) else str(value)
    text = " ".join(_BAD.sub(" ", text).split())
    return text[:max_len].rstrip()


def is_clean(text: str, max_len: int = MAX_TEXT_LEN) -> bool:
    """Whether ``text`` passes unchanged (what the schema's pattern and length accept)."""
    return len(text) <= max_len and _BAD.search(text) is None
