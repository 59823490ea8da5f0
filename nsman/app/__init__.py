"""A browser demo of the reasoning (``python -m nsman.app`` or ``make app``): pick a scene, type a query,
see the concept tags, the program, each executed step with the objects it outputs drawn over the image,
and the answer or the explained failure; a "GT perception" toggle runs the same program on the
ground-truth scene graph.

:mod:`nsman.app.reasoning` computes what the page shows (no browser, no Gradio: the unit tests call it);
:mod:`nsman.app.page` is the Gradio page over it. Both go through :class:`nsman.models.nsman.NSMAN`, the
one inference object eval, the robot and the dialogue use.
"""

from nsman.app.reasoning import Reasoner, Scene, View

__all__ = ["Reasoner", "Scene", "View"]
