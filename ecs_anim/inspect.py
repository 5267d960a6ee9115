"""The simulated state of an App as JSON (docs/cli.md, ``inspect --json``) or as a short summary for people."""

from __future__ import annotations


def state(app) -> dict:
    """``{"time": t, "entities": {name: {...}}}`` with each registered inspector's fields."""
    return {"time": app.clock.time, "entities": {name: entity_state(app, entity) for name, entity in app.names.items()}}


def entity_state(app, entity: int) -> dict:
    """One entity's fields in ``state``: each registered inspector's."""
    out: dict = {}
    for inspector in app.inspectors:
        component = app.try_component(entity, inspector.component)
        if component is None:
            continue
        value = inspector.to_json(component)
        if inspector.key is None:
            out.update(value)
        else:
            out[inspector.key] = value
    return out


def summary(app) -> str:
    """A few lines per entity; never whole arrays."""
    c = app.clock
    lines = [f"time {c.time:g} s after {c.steps} steps of {c.timestep * 1000:g} ms; {len(app.names)} entities"]
    for name, entity in app.names.items():
        parts = []
        for inspector in app.inspectors:
            component = app.try_component(entity, inspector.component)
            if component is not None and inspector.summary is not None:
                label = f"{inspector.key}: " if inspector.key else ""
                parts.append(label + inspector.summary(component))
        lines.append(f"  {name}: " + "; ".join(parts))
    return "\n".join(lines)


def profile_report(app) -> str:
    """Mean and total time per step of each system, slowest first."""
    rows = sorted(app.profile.items(), key=lambda kv: -sum(kv[1]))
    lines = [f"{'system':32s} {'steps':>6s} {'mean ms':>9s} {'total ms':>9s}"]
    for name, times in rows:
        lines.append(f"{name:32s} {len(times):6d} {1e3 * sum(times) / len(times):9.4f} {1e3 * sum(times):9.2f}")
    return "\n".join(lines)
