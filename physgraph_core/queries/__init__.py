"""Task queries over a scene graph: "open the top left drawer of the kitchen counter".

A query reasoner (the ``query_reasoner`` plugin kind, ``interfaces.QueryReasoner``:
``offline`` and ``litellm`` are first-party) answers a task phrase against a
``SceneIndex`` with ranked candidate targets (part ids), the point to interact at, the
joint to actuate and the task's safety warnings. By concern:

* ``text``: normalisation, verbs and their target parts, position words;
* ``index``: the scene index (part geometry, fronts, grid position words, object names),
  candidates and the answer type;
* ``answer``: the interaction point and joint of a chosen candidate (any reasoner);
* ``safety``: the rule table of unsafe objects for a task;
* ``evaluate``: a run's files, the ground truth's queries answered and scored.
"""

from .answer import build_answer, interaction, joint_info
from .evaluate import (answer_queries, answer_truth_queries, default_query_reasoner,
                       evaluate_affordance, evaluate_affordance_run, load_run)
from .index import (BAND_TOL, Candidate, IndexedObject, IndexedPart, NoMatchError, QueryAnswer,
                    SceneIndex, grid_words, open_sign)
from .safety import SAFETY_RULES, safety_warnings
from .text import (CONTROLS, EXACT, MIN_SCORE, MOVERS, POSITION_WORDS, SYNONYMS, VERB_TARGETS,
                   Similarities, escape_label, label_words, normalise, split_verb)

__all__ = [
    "BAND_TOL", "CONTROLS", "Candidate", "EXACT", "IndexedObject", "IndexedPart", "MIN_SCORE",
    "MOVERS", "NoMatchError", "POSITION_WORDS", "QueryAnswer", "SAFETY_RULES", "SYNONYMS",
    "SceneIndex", "Similarities", "VERB_TARGETS", "answer_queries", "answer_truth_queries",
    "build_answer", "default_query_reasoner", "escape_label", "evaluate_affordance",
    "evaluate_affordance_run", "grid_words", "interaction", "joint_info", "label_words",
    "load_run", "normalise", "open_sign", "safety_warnings", "split_verb",
]
