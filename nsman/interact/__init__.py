"""Interactive repair dialogue: a failed step becomes a question to the user; the answer's concepts
repair the program (:mod:`nsman.interact.dialogue`)."""

from nsman.interact.dialogue import Dialogue, Turn, concepts_in, repair

__all__ = ["Dialogue", "Turn", "concepts_in", "repair"]
