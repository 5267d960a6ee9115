"""What ``ecs-anim bake`` stores: the bake plugin's registry of channels (cache.py reads it).

A feature whose components change over time registers one channel per component in its own
``build(app)``: ``app.register(BAKE_CHANNELS, "skins", BakeChannel(Skin, {...}))`` (the particles,
skinning plugins do). This module imports neither Zarr nor Dask, so registering costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass, field as _field
from typing import Callable as _Callable

from ecs_anim.registries import Registry as _Registry


@_dataclass(slots=True)
class BakeChannel:
    """What ``ecs-anim bake`` stores of each entity with ``component`` (systems/bake/cache.py),
    under ``kind/<i>/<field>``.

    fields  : array field name -> row width (3 for (n, 3), 0 for (n,)), float32 in the cache,
              read from and written back to the component's attributes of those names
    count   : ``count(component) -> n``, the rows each field has
    include : ``include(component) -> bool``: stored at all (None: always)
    replace : write a cached frame back by rebinding the attributes (True) or into the
              component's arrays in place (False)
    derive  : ``derive(component, world)`` after a frame is put back: state drawn from the
              entity's world matrix (4, 4), not stored (a bone's box); with no fields, the
              channel stores nothing
    """

    component: type
    fields: dict = _field(default_factory=dict)
    count: _Callable | None = None
    include: _Callable | None = None
    replace: bool = False
    derive: _Callable | None = None


BAKE_CHANNELS = _Registry("bake channels", BakeChannel, "bake channel")
"""kind -> BakeChannel (``particles``, ``skins``, ``bones`` built in)."""
