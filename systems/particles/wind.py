"""Wind: a uniform force along a direction whose strength gusts smoothly over time.

YAML, as an item of an emitter entity's ``forces:``::

    forces:
      - wind: {direction: [1, 0, 0], strength: 2, gust: {amplitude: 1, period: 1.5}}

F(t) = unit(direction) * (strength + amplitude * g(t / period)), newtons on every particle.
g is smooth value noise in [-1, 1]: random knot values at whole multiples of ``period``,
joined by the quintic smootherstep, so F is continuous with a continuous derivative and
|dF/dt| <= 3.75 * amplitude / period. The knots come from ``app.rng`` with a stream named by
the entity and the wind's values (or by ``gust.seed``, to give several emitters the same
gusts), so the same scene and seed give the same gusts and a restart replays them.
"""

from __future__ import annotations

import math

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.forces import FORCES, Force, ForceKind
from ecs_anim.schema import Float, Int, Record, Vec

KNOTS = 256
"""Gust knots drawn per wind; the noise repeats after KNOTS periods (seamlessly: it wraps)."""

GUST_SLOPE = 3.75
"""Largest |dg/ds| of the gust noise (smootherstep's 1.875 times the largest knot step, 2)."""


SCHEMA = Record(
    {
        "direction": Vec(3, default=(1, 0, 0), nonzero=True,
                         doc="world-space direction the wind pushes towards; normalised; must be non-zero"),
        "strength": Float(default=1.0, doc="newtons along direction: the mean force on every particle"),
        "gust": Record(
            {
                "amplitude": Float(default=0.0, min=0.0, doc="newtons: the force is strength + amplitude * "
                                   "g(t / period), g smooth noise in [-1, 1]"),
                "period": Float(default=1.0, positive=True, doc="seconds between independent gust values (g is "
                                "C1: |dF/dt| <= 3.75 amplitude / period)"),
                "seed": Int(default=None, doc="winds naming the same seed gust alike (several emitters in one "
                            "storm); default: a stream from the scene seed, the entity and the wind's values"),
            },
            default={"amplitude": 0.0, "period": 1.0, "seed": None},
            doc="smooth random gusts around strength (none by default)",
        ),
    },
)


def smootherstep(s):
    """6s^5 - 15s^4 + 10s^3: 0 at 0, 1 at 1, first and second derivatives 0 at both ends."""
    return s * s * s * (s * (s * 6.0 - 15.0) + 10.0)


def wind(force):
    """The wind's rule: the same newtons on every particle (``force``, this step's (3,) vector)."""
    return force[0], force[1], force[2]


class Wind(Force):
    """A uniform force along ``direction`` (unit (3,) float64) of ``strength`` newtons plus a
    smooth gust of up to ``amplitude`` newtons that changes over ``period`` seconds."""

    kernel = wind

    def __init__(self, direction, strength: float, amplitude: float = 0.0, period: float = 1.0,
                 rng: np.random.Generator | None = None):
        direction = np.asarray(direction, dtype=np.float64).reshape(3)
        self.direction = direction / np.linalg.norm(direction)
        self.strength, self.amplitude, self.period = float(strength), float(amplitude), float(period)
        rng = rng if rng is not None else np.random.default_rng(0)
        self.knots = rng.uniform(-1.0, 1.0, KNOTS).tolist()  # plain floats: one scalar lookup per step

    def gust(self, t: float) -> float:
        """g(t / period) in [-1, 1], the smooth noise that scales ``amplitude``."""
        s = t / self.period
        k = math.floor(s)
        f = s - k
        a, b = self.knots[k % KNOTS], self.knots[(k + 1) % KNOTS]
        return a + (b - a) * smootherstep(f)

    def magnitude(self, t: float) -> float:
        """Newtons along ``direction`` at time ``t``."""
        if self.amplitude == 0.0:
            return self.strength
        return self.strength + self.amplitude * self.gust(t)

    def parameters(self, t: float) -> dict:
        return {"force": self.direction * self.magnitude(t)}

    def __repr__(self) -> str:
        return (f"Wind({self.direction.round(3).tolist()} x {self.strength:g} N, "
                f"gust {self.amplitude:g} N / {self.period:g} s)")


def build_wind(value: dict, ctx) -> Wind:
    gust = value["gust"]
    if gust["seed"] is not None:  # shared gusts: every wind with this seed blows alike
        stream = f"wind:seed:{gust['seed']}"
    else:  # the entity and what the wind says: stable across runs, restarts and edits elsewhere
        stream = f"wind:{ctx.name}:{[float(x) for x in value['direction']]}:{value['strength']!r}:{gust['amplitude']!r}:{gust['period']!r}"
    return Wind(value["direction"], value["strength"], gust["amplitude"], gust["period"], rng=ctx.app.rng(stream))


class WindPlugin(Plugin):
    """Force kind ``wind`` (see the module docstring)."""

    name = "wind"

    def build(self, app: App) -> None:
        app.register(FORCES, "wind", ForceKind(SCHEMA, build_wind,
                                               doc="{direction, strength, gust: {amplitude, period}}: newtons, gusting smoothly"))
