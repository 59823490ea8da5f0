"""Spatial concepts of the tabletop domain (appendix "Spatial Relation Resolution").

Relations read "n is r of m" from the robot's perspective. Their phrasings live in the vocabulary
(``data/vocabulary.json``); their truth is computed in :mod:`nsman.scene.relations`.
"""

from __future__ import annotations

# Binary relations, in the fixed order of the relation tensor's first axis.
RELATIONS: tuple[str, ...] = ("left", "right", "behind", "front", "closer", "further", "bigger", "smaller", "next")
# Locations are ``locate`` over one of these relations (leftmost = the object left of most others).
LOCATIONS: tuple[str, ...] = ("left", "right", "front", "behind", "closer", "further", "bigger", "smaller")
# Hyper-relations "n is h m than k", in the order of the hyper-relation tensor's first axis.
HYPER_RELATIONS: tuple[str, ...] = ("closer", "further")

# Thresholds of the appendix (workspace-normalised units).
SIZE_THRESHOLD = 0.45  # relative volume margin for bigger / smaller (DESIGN.md section 5)
NEXT_THRESHOLD = 0.25  # centre distance for next-to

RELATION_INDEX = {r: i for i, r in enumerate(RELATIONS)}
HYPER_INDEX = {h: i for i, h in enumerate(HYPER_RELATIONS)}
