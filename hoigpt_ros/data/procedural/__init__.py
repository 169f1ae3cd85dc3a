"""The procedural HOI corpus: physically consistent two-hand manipulation sequences.

World: z up, table plane z = 0, the person on the -y side. Each sequence has one object
(a random instance of a :mod:`hoigpt_ros.core.objects` type) and 1-4 actions. Rules:

* the object moves (pose or articulation) only while a hand holds it; otherwise it rests
  upright on the table (base at z = 0) and does not move;
* a held object moves rigidly with the holding hand(s): each hand keeps a grasp fixed
  in the frame of the part it holds (:mod:`hoigpt_ros.data.grasping`: fingertips closed
  onto the SDF);
* free hands rest on the table beside the body with a small idle drift, or reach /
  retreat along min-jerk paths through a pre-grasp pose;
* contact labels come from :func:`hoigpt_ros.core.geometry.contact_labels`, and caption
  hand wording (left / right / both) from those labels per action segment.

Sequences are deterministic for ``(seed, index)``; a sequence that breaks a rule (object
moving without contact, penetration > 2 mm on more than 2% of its frames) is redrawn.
"""

from __future__ import annotations

from .motion import (DEFAULT_UNSEEN, FPS, GENERATOR_NAME, GENERATOR_VERSION,
                     MAX_FRAME_PENETRATION_M, MAX_SECONDS, MIN_SECONDS, NUM_POINTS,
                     PENETRATION_LIMIT_M, TABLE_SLACK_M, VARIANTS_PER_TYPE, VERBS, object_variant)
from .queries import hand_object_queries
from .corpus import CorpusConfig, generate_sequence, iter_sequences, synthesize_corpus

__all__ = [
    "DEFAULT_UNSEEN", "FPS", "GENERATOR_NAME", "GENERATOR_VERSION", "MAX_FRAME_PENETRATION_M",
    "MAX_SECONDS", "MIN_SECONDS", "NUM_POINTS", "PENETRATION_LIMIT_M", "TABLE_SLACK_M",
    "VARIANTS_PER_TYPE", "VERBS", "object_variant", "hand_object_queries", "CorpusConfig",
    "generate_sequence", "iter_sequences", "synthesize_corpus",
]
