"""Built-in bodies.

* :mod:`pdeanim.shapes.fish` -- eel, trout, tropical fish, shark and dolphin as
  PDE bodies with blended fins (:func:`species_names`, :func:`fish_body`,
  :func:`fish_curves`, :func:`fish_curve_set`).
* :mod:`pdeanim.shapes.examples`, :mod:`pdeanim.shapes.human` -- the example body
  and the mannequin.
"""

from .fish import fish_body, fish_curve_set, fish_curves, species_names

__all__ = ["species_names", "fish_body", "fish_curves", "fish_curve_set"]
