"""A particle system plugin: colour by age (YAML ``fade: {young, old, span}`` on an emitter entity).

Not an entry point (a scene names it: ``plugins: [ecs_anim_vortex.fade:FadePlugin]``). The
system is one rule, ``fade``, registered in PARTICLE_SYSTEMS: it runs after the death rule on
every particle of the pools whose entity has a ``fade:``, fused into the compiled particle pass
(or on numpy columns when the pool steps on the numpy path), so colours follow ages at no
extra pass over the pool.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.schema import Float, Record, Vec
from ecs_anim.systems.particles.rules import PARTICLE_SYSTEMS, ParticleSystem

__all__ = ["Fade", "FadePlugin", "fade"]


def fade(age, young, old, span):
    """The fade rule: colour = young + (old - young) min(age / span, 1), linear RGB, float32."""
    u = np.minimum(age / span, np.float32(1.0))
    return (young[0] + (old[0] - young[0]) * u, young[1] + (old[1] - young[1]) * u,
            young[2] + (old[2] - young[2]) * u)


@dataclass(slots=True)
class Fade:
    """Colour by age (YAML ``fade:``): young at birth, old from ``span`` seconds on.

    young, old : (3,) float32, linear RGB
    span       : seconds from young to old
    """

    young: np.ndarray
    old: np.ndarray
    span: float

    schema = Record({"young": Vec(3, default=(1.0, 0.9, 0.5), min=0.0, doc="linear RGB at birth"),
                     "old": Vec(3, default=(0.3, 0.05, 0.0), min=0.0, doc="linear RGB from span seconds on"),
                     "span": Float(default=1.0, positive=True, doc="seconds from young to old")})

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Fade":
        return cls(np.asarray(value["young"], np.float32), np.asarray(value["old"], np.float32), float(value["span"]))


def fade_parameters(step):
    """The rule's parameters for a pool whose entity has a Fade, else None (not this pool)."""
    component = step.app.try_component(step.entity, Fade)
    if component is None:
        return None
    return {"young": component.young, "old": component.old, "span": np.float32(component.span)}


class FadePlugin(Plugin):
    """Component ``fade`` and the particle system of the same name (see the module docstring)."""

    name = "fade"

    def build(self, app: App) -> None:
        app.add_component("fade", Fade)
        app.register(PARTICLE_SYSTEMS, "fade", ParticleSystem(fade, ("color",), fade_parameters,
                                                              doc="colour by age, young to old over span seconds"))
