"""Label normalisation and the label similarity behind every top-K recall.

Open-vocabulary labels are free text, so the metrics compare them through a similarity
(OpenFunGraph ranks the dataset vocabulary by CLIP/BERT text-embedding cosine). The
offline default here is lexical: an exact match of normalised labels scores 1, anything
else the Jaccard index of the word tokens. A text-embedding similarity can be passed
anywhere a ``LabelSimilarity`` is taken.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable

LabelSimilarity = Callable[[str, str], float]
"""``similarity(predicted, candidate)``: larger is more alike; both already normalised."""

_SEPARATORS = re.compile(r"[_\-\s]+")


def normalise_label(label: str) -> str:
    """Lower-case, strip, ``_``/``-`` to spaces, runs of whitespace to one space."""
    return _SEPARATORS.sub(" ", label.strip().lower()).strip()


def lexical_similarity(a: str, b: str) -> float:
    """1 for equal normalised labels, else the Jaccard index of their word tokens."""
    a, b = normalise_label(a), normalise_label(b)
    if a == b:
        return 1.0
    ta, tb = set(a.split()), set(b.split())
    union = ta | tb
    return len(ta & tb) / len(union) if union else 0.0


def vocabulary(labels: Iterable[str]) -> list[str]:
    """The distinct normalised labels, sorted (the candidates a prediction is ranked over)."""
    return sorted({normalise_label(x) for x in labels if normalise_label(x)})


def in_top_k(predicted: str, truth: str, vocab: list[str], k: int,
             similarity: LabelSimilarity = lexical_similarity) -> bool:
    """Whether ``truth`` ranks within the top ``k`` of ``vocab`` by similarity to ``predicted``.

    Conservative on ties: the rank of ``truth`` is the number of vocabulary entries whose
    similarity is >= its own (itself included), so a tie pushes it down. A similarity of
    zero or less never counts as recalled (else a label sharing no word with anything
    would be "recalled" whenever the vocabulary has at most ``k`` entries).
    """
    return rank_of(predicted, truth, vocab, similarity) <= k


def rank_of(predicted: str, truth: str, vocab: list[str],
            similarity: LabelSimilarity = lexical_similarity) -> float:
    """The conservative 1-based rank of ``truth`` (``inf`` when it cannot be recalled)."""
    p, t = normalise_label(predicted), normalise_label(truth)
    s_truth = similarity(p, t)
    if not s_truth > 0.0:
        return float("inf")
    others = sum(1 for v in vocab if v != t and similarity(p, v) >= s_truth)
    return float(1 + others)
