"""The base of the systems that step the particle pools."""

from __future__ import annotations

from ecs_anim import System
from ecs_anim.components.particles import Particles


class PoolSystem(System):
    """A system whose state from step to step is the pools (``System.carries``): it simulates
    wherever a pool exists (docs/architecture.md, time)."""

    carries = (Particles,)  #: the pools: all it keeps from step to step besides its attributes

    def simulates(self) -> bool:
        return any(True for _ in self.query(Particles))
