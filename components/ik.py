"""IK: chains of bones bent so their end reaches a target, or stays above a floor (docs/animation.md, "IK").

``ik:`` is a list of chains on a character's entity (one with skeleton: or gltf:; bones are
named as in the file), or on any entity whose chains name bone entities in full::

    ik:
      - {bones: [LeftUpLeg, LeftLeg, LeftFoot], floor: 0}          # foot IK: the ankle stays above the floor
      - {bones: [RightArm, RightForeArm, RightHand], target: ball, pole: [0, 1, -1]}
      - {bones: [Spine, Chest, Neck, Head], solver: fabrik, target: [0, 1.8, 0.4]}
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim.components.animator import WeightCurve
from ecs_anim.schema import Either, Enum, Float, Int, List, Record, Str, Vec

SOLVERS = ("two_bone", "fabrik")


def _check_chain(value, nodes, node, where):
    given = [key for key in ("target", "floor") if value[key] is not None]
    if len(given) != 1:
        return where.fail(node, "a chain reaches for a target: (a point or an entity) or stays above a floor: "
                                f"(a height), got {' and '.join(given) if given else 'neither'}")
    solver = value["solver"] or ("two_bone" if len(value["bones"]) == 3 else "fabrik")
    if solver == "two_bone" and len(value["bones"]) != 3:
        return where.child("bones").fail(nodes["bones"], f"the two_bone solver takes 3 bones (upper, lower, end), got "
                                                         f"{len(value['bones'])}; use solver: fabrik for longer chains")
    value["solver"] = solver
    if value["end"] == "level" and value["floor"] is None:
        return where.child("end").fail(nodes["end"], "end: level turns the end flat on a floor: give floor: too")
    value["end"] = value["end"] or ("level" if value["floor"] is not None else "keep")
    return value


CHAIN_SCHEMA = Record(
    {
        "bones": List(Str(), min_items=2, doc="the chain from its first bone to its end, each a child of the one "
                                              "before: names of the entity's skeleton or glTF joints, or entities"),
        "solver": Enum(SOLVERS, default=None, doc="two_bone (analytic, with a pole; 3 bones) or fabrik (any length); "
                                                  "default two_bone for 3 bones, else fabrik"),
        "target": Either(Vec(3), Str(), default=None,
                         doc="where the end goes: a point [x, y, z] in this entity's space, or an entity (its origin)"),
        "floor": Float(default=None, doc="foot IK: the height (world y, metres) of a floor the end stays above"),
        "height": Float(default=None, min=0.0, doc="with floor:, how high above the floor the end stays (metres; "
                                                   "default its height in the rest pose)"),
        "pole": Either(Vec(3), Str(), default=None,
                       doc="two_bone: the point (this entity's space) or entity the middle joint bends towards; default "
                           "the plane the animation bends in"),
        "bend": Vec(3, default=(0, 0, 1), nonzero=True,
                    doc="the direction (this entity's space) a chain bends when the animation holds it straight"),
        "weight": WeightCurve(default=1.0, doc="0: the animated pose, 1: solved; a number or keys [[time, weight], ...]"),
        "iterations": Int(default=32, min=1, max=1000, doc="fabrik: the most passes per step"),
        "tolerance": Float(default=1e-6, positive=True, doc="fabrik: metres from the target at which it stops"),
        "end": Enum(("keep", "follow", "level"), default=None,
                    doc="the end bone's rotation: keep its animated world rotation, follow the bone before it, or "
                        "level (with floor:): turned to its rest rotation as it nears the floor, fully within "
                        "height of it, so a foot lands flat; default level with floor:, else keep"),
    },
    validate=_check_chain,
    doc="one chain",
)

IK_SCHEMA = List(CHAIN_SCHEMA, min_items=1, doc="chains of bones solved after the clips, before skinning "
                                                "(docs/animation.md, IK)")


@dataclass(slots=True)
class Chain:
    """One chain, resolved: bone entities root to end, its target and settings (IKSystem solves it).

    bones    : list[int], entity ids, each a child of the one before
    target   : (3,) float64 point in the owner's space, an entity id, or None (floor)
    floor    : world height of the floor (metres), or None
    height   : metres above the floor for the end (None: the rest height, found by IKSystem)
    pole     : (3,) point in the owner's space, an entity id, or None
    bend     : (3,) float64 direction in the owner's space
    """

    bones: list[int]
    solver: str
    target: object = None
    floor: float | None = None
    height: float | None = None
    pole: object = None
    bend: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    weight: object = 1.0
    iterations: int = 32
    tolerance: float = 1e-6
    end: str = "keep"
    names: list[str] = field(default_factory=list)
    rest_end: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))  #: the end's rest rotation, owner space


@dataclass(slots=True)
class IK:
    """The IK chains of one entity (the owner: its space is where point targets and poles are)."""

    chains: list[Chain] = field(default_factory=list)

    schema = IK_SCHEMA

    @classmethod
    def from_yaml(cls, value: list, ctx) -> "IK":
        ik = cls()
        ctx.defer(lambda: _resolve(ik, value, ctx))
        return ik


def _resolve(ik: IK, value: list, ctx) -> None:
    from ecs_anim.components.transform import Transform
    from ecs_anim.schema import child_node, did_you_mean
    from ecs_anim.systems.animation.retarget import short_name

    from ecs_anim.systems.animation.clips import character_bones

    app = ctx.app
    names, entities = character_bones(ctx)
    bones = dict(zip(names, entities)) | {short_name(n): e for n, e in zip(names, entities)}
    for i, spec in enumerate(value):
        node = ctx.node.value[i] if hasattr(ctx.node, "value") and i < len(ctx.node.value) else ctx.node
        key = f"ik.{i}"

        def entity_of(name: str, what: str):
            found = bones.get(name, ctx.lookup(name))
            if found is None:
                ctx.error(f"ik: chain {i}: {what} {name!r} is neither a bone of this entity's skeleton nor an entity"
                          f"{did_you_mean(name, list(bones) + list(app.names))}", child_node(node, "bones"), key=key)
            return found

        entities = [entity_of(name, "bone") for name in spec["bones"]]
        if any(e is None for e in entities):
            continue
        broken = next((k for k in range(1, len(entities))
                       if app.try_component(entities[k], Transform).parent != entities[k - 1]), None)
        if broken is not None:
            ctx.error(f"ik: chain {i}: {spec['bones'][broken]!r} is not a child of {spec['bones'][broken - 1]!r}; each "
                      f"bone of a chain is a child of the one before", child_node(node, "bones"), key=key)
            continue
        chain = Chain(entities, spec["solver"], floor=spec["floor"], height=spec["height"], bend=spec["bend"],
                      weight=spec["weight"], iterations=spec["iterations"], tolerance=spec["tolerance"], end=spec["end"],
                      names=list(spec["bones"]))
        for attr in ("target", "pole"):
            given = spec[attr]
            if isinstance(given, str):
                found = ctx.lookup(given)
                if found is None:
                    ctx.error(f"ik: chain {i}: {attr} {given!r} is no entity{did_you_mean(given, list(app.names))}",
                              child_node(node, attr), key=key)
                    chain = None
                    break
                if found in entities:
                    ctx.error(f"ik: chain {i}: {attr} {given!r} is a bone of the chain itself", child_node(node, attr), key=key)
                    chain = None
                    break
                setattr(chain, attr, found)
            elif given is not None:
                setattr(chain, attr, np.asarray(given, dtype=np.float64))
        if chain is not None:
            ik.chains.append(chain)
