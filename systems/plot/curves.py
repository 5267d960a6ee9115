"""What ``ecs-anim plot`` draws: the plot plugin's registry of curve getters (command.py reads it).

A feature whose component carries animation curves registers it in its own ``build(app)``:
``app.register(CURVES, Variation, Curves(Variation, lambda v: v.splines))`` (the core plugin
does). This module imports no matplotlib, so registering costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass
from typing import Callable as _Callable

from ecs_anim.registries import Registry as _Registry


@_dataclass(slots=True)
class Curves:
    """The curves of an entity with ``component``.

    curves : ``curves(component) -> {channel: curve}``, channel one of command.CHANNELS; a
             curve has ``times`` (its keys, seconds) and ``evaluate(t) -> (len(t), k)``
    """

    component: type
    curves: _Callable


CURVES = _Registry("curves", Curves, "curves of")
"""Component class -> Curves."""
