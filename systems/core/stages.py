"""The stages of a simulation step that the built-in plugins fill, in order (ecs_anim.Stage:
the engine itself defines only RENDER). A plugin's own stage goes between them by rank, e.g.
``Stage("cloth", 2.5)`` after DYNAMICS and before AGING."""

from __future__ import annotations

from ecs_anim import Stage

KEYFRAMING = Stage("keyframing", 0)  #: splines to transform values, then world matrices (core plugin)
EMISSION = Stage("emission", 1)  #: particles born: all at time 0, replacements after (particles plugin)
DYNAMICS = Stage("dynamics", 2)  #: forces summed, particles integrated, collisions resolved
AGING = Stage("aging", 3)  #: ages advanced and the death rule drawn
SKINNING = Stage("skinning", 4)  #: bone matrices, then skinned vertices (skin plugin)
RENDER = Stage.RENDER  #: drawing (the engine's): not part of a simulation step

PARTICLES = (EMISSION, DYNAMICS, AGING)
"""The stages the particle systems fill (the fused step and prewarm look in them)."""
PARTICLE_RANKS = tuple(stage.rank for stage in PARTICLES)
"""Their ranks: floats compare without a Python-level ``Stage.__eq__`` on a step's hot path."""
