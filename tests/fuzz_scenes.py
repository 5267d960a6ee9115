"""The project's mutation fuzzer: mutants of the shipped scenes through validate, inspect, render.

Each mutant is a shipped scene with one to three seeded text mutations (a number made hostile,
a line dropped, doubled or re-indented, a key renamed, a value turned into a list or a mapping,
the file cut short, a tab or an alias put in). Every mutant runs through one command in this
process (``ecs_anim.cli.main``) under an alarm. The contract checked for each (docs/cli.md):

- exit status 0 or 2, never a traceback (any exception out of ``main``) or a hang;
- an exit 2 names ``file:line`` of the mutant;
- the mutant's bytes are unchanged afterwards;
- within 20 s of CPU and a 4 GB address space (MUTANT_CPU_SECONDS, MUTANT_MEMORY).

A signal (a crash in a driver) kills this process; ``tests/test_fuzz.py`` runs it as a child
and names the mutant that was running. Run by hand::

    python tests/fuzz_scenes.py --count 2000 --seed 7

prints one JSON line per mutant and exits 1 if any broke the contract. ``--big`` runs big
scenes instead (pools of up to 50M particles, up to 1M entities, 4096 x 4096 spheres), each in a
child process under a 4 GB address space and 40 CPU seconds: exit 0, 1 or 2, no traceback, no
signal (SIGABRT, SIGSEGV, SIGXCPU), an exit 2 located::

    python tests/fuzz_scenes.py --big --count 10 --seed 7 --work /tmp/big
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import random
import re
import shutil
import signal
import sys
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))
SIDE_FILES = sorted(p for p in (ROOT / "scenes").iterdir() if p.suffix != ".yaml")

EXTREME_NUMBERS = ("0", "-1", "-0.0", "1e308", "-1e308", "5e-324", "1e-300", "1e-306", "1e9", "2e30", "-2e30",
                   "1e-30", "50000000", "4096", "9223372036854775808", "1.5", "1e5", "-1e5")
"""Numbers a scene may hold that the systems may not be able to compute with: most mutants
should pass the schema and reach the systems. Not 0.001: as a timestep (1 us, the smallest
allowed) a render at 0.3 s is 300,000 steps, a long job within the documented limits, not a hang."""
HOSTILE_NUMBERS = EXTREME_NUMBERS * 3 + (".nan", ".inf", "-.inf", "0x10", "1_000", "1:30", "007", "abc", "''",
                                         "~", "true", "[]", "{}", "[1, 2]", "!!int x")
HOSTILE_VALUES = ("[]", "{}", "~", "[[1, 2, 3]]", "{a: 1}", "''", "-1", "1e308", "*nope", "!!binary AAAA",
                  "[1, 2, 3]", "'../../../../etc/passwd'", "/dev/zero")
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.])")
KEY = re.compile(r"^(\s*-?\s*)([A-Za-z_]\w*):")
COMMANDS = ("validate", "inspect", "inspect_json", "render")
MUTANT_CPU_SECONDS = 20
"""CPU seconds one mutant may take before it counts as a hang (the slowest shipped scene renders in
about 1 s); CPU, not wall time, so a machine shared with other work does not fail the run."""
MUTANT_WALL_SECONDS = 180
"""Wall seconds before a mutant that uses no CPU (blocked on a read) counts as a hang."""

MUTANT_MEMORY = 4 * 10**9
"""Address space the mutants run in (this process's, as the big cases'): a mutant that asks for
more (a pool of 50M particles, say) must be refused by the memory plan, located, not simulated
for minutes; within it every mutant's work fits MUTANT_CPU_SECONDS."""


class Hang(Exception):
    pass


def mutate(text: str, rng: random.Random) -> str:
    """``text`` with one to three mutations chosen by ``rng``."""
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        text = rng.choice(MUTATIONS)(text, rng)
    return text


def _number(text, rng):
    """One number made hostile, on a line chosen uniformly (a keyframe table has hundreds of
    numbers on a few lines; a timestep has one)."""
    lines = _lines(text)
    numbered = [i for i, line in enumerate(lines) if NUMBER.search(line) and not line.lstrip().startswith("#")]
    if not numbered:
        return text
    i = rng.choice(numbered)
    m = rng.choice(list(NUMBER.finditer(lines[i])))
    lines[i] = lines[i][: m.start()] + rng.choice(HOSTILE_NUMBERS) + lines[i][m.end():]
    return "\n".join(lines)


def _lines(text):
    return text.split("\n")


def _drop_line(text, rng):
    lines = _lines(text)
    del lines[rng.randrange(len(lines))]
    return "\n".join(lines)


def _double_line(text, rng):
    lines = _lines(text)
    i = rng.randrange(len(lines))
    lines.insert(i, lines[i])
    return "\n".join(lines)


def _indent(text, rng):
    lines = _lines(text)
    i = rng.randrange(len(lines))
    lines[i] = rng.choice(("  ", "\t", " ")) + lines[i] if rng.random() < 0.7 else lines[i][2:]
    return "\n".join(lines)


def _rename_key(text, rng):
    lines = _lines(text)
    keyed = [i for i, line in enumerate(lines) if KEY.match(line)]
    if not keyed:
        return text
    i = rng.choice(keyed)
    m = KEY.match(lines[i])
    others = [KEY.match(lines[j]).group(2) for j in keyed]
    new = rng.choice(others + [m.group(2)[:-1], m.group(2) + "s", "children", "entities", "name", "plugins"])
    lines[i] = m.group(1) + new + lines[i][m.end(2):]
    return "\n".join(lines)


def _replace_value(text, rng):
    lines = _lines(text)
    keyed = [i for i, line in enumerate(lines) if KEY.match(line) and ":" in line]
    if not keyed:
        return text
    i = rng.choice(keyed)
    head = lines[i][: KEY.match(lines[i]).end()]
    lines[i] = f"{head} {rng.choice(HOSTILE_VALUES)}"
    return "\n".join(lines)


def _truncate(text, rng):
    return text[: rng.randrange(len(text) + 1)]


def _alias(text, rng):
    lines = _lines(text)
    keyed = [i for i, line in enumerate(lines) if KEY.match(line)]
    if len(keyed) < 2:
        return text
    a, b = sorted(rng.sample(keyed, 2))
    head_a = lines[a][: KEY.match(lines[a]).end()]
    lines[a] = head_a + " &x" + lines[a][len(head_a):]
    head_b = lines[b][: KEY.match(lines[b]).end()]
    lines[b] = head_b + " *x"
    return "\n".join(lines)


def _byte(text, rng):
    i = rng.randrange(len(text) + 1)
    return text[:i] + rng.choice(("\x00", "\ufeff", "é", "\x85", "{", "[", "]", ":", "#", "&", "*", "!", "%", "@")) + text[i:]


MUTATIONS = (_number,) * 12 + (_drop_line, _double_line, _indent, _rename_key, _replace_value,
             _replace_value, _truncate, _alias, _byte)


def arguments(command: str, scene: Path, out: Path, rng: random.Random) -> list[str]:
    time = rng.choice(("0", "0.05", "0.3", "1"))
    if command == "validate":
        return ["validate", str(scene)]
    if command == "inspect":
        return ["inspect", str(scene), "--time", time]
    if command == "inspect_json":
        return ["inspect", str(scene), "--time", time, "--json"]
    return ["render", str(scene), "--time", time, "--size", "32x32", "-o", str(out)]


def run_one(argv: list[str]) -> dict:
    """One CLI run in this process: exit status, stderr, and the traceback if one escaped."""
    from ecs_anim import cli

    err = io.StringIO()
    result = {"argv": argv}
    signal.setitimer(signal.ITIMER_PROF, MUTANT_CPU_SECONDS)
    signal.alarm(MUTANT_WALL_SECONDS)
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            result["status"] = cli.main(argv)
    except SystemExit as exc:
        result["status"] = exc.code
    except Hang:
        result["status"], result["broke"] = None, f"no result after {MUTANT_CPU_SECONDS} s of CPU or {MUTANT_WALL_SECONDS} s"
    except BaseException:  # noqa: BLE001 - the contract: nothing escapes main
        result["status"], result["broke"] = None, "traceback:\n" + traceback.format_exc(limit=-6)
    finally:
        signal.alarm(0)
        signal.setitimer(signal.ITIMER_PROF, 0)
    result["stderr"] = err.getvalue()[-2000:]
    return result


def check(result: dict, scene: Path, before: bytes) -> str | None:
    """Why ``result`` breaks the contract, or None."""
    if result.get("broke"):
        return result["broke"]
    if result["status"] not in (0, 2):
        return f"exit status {result['status']}"
    if result["status"] == 2 and not re.search(re.escape(str(scene)) + r":\d+:", result["stderr"]):
        return "exit 2 without file:line"
    if scene.read_bytes() != before:
        return "the scene file was modified"
    return None


def _warm_up() -> None:
    """Compile the numba kernels (collisions, splines) before any alarm is set: on a fresh
    checkout their first compile takes seconds of CPU, which is not a mutant's doing."""
    from ecs_anim import App

    for name in ("collisions.yaml", "mocap.yaml"):
        App().load(ROOT / "scenes" / name).advance_to(0.05)


def run(count: int, seed: int, work: Path, commands=COMMANDS, report=print) -> int:
    """Run ``count`` mutants seeded by ``seed`` in folder ``work``; returns how many broke."""
    def hang(signum, frame):
        raise Hang

    signal.signal(signal.SIGALRM, hang)
    signal.signal(signal.SIGPROF, hang)
    for side in SIDE_FILES:
        shutil.copy(side, work / side.name)
    _warm_up()
    rng = random.Random(seed)
    broken = 0
    for i in range(count):
        source = rng.choice(SCENES)
        scene = work / f"m{i:05d}_{source.name}"
        text = mutate(source.read_text(encoding="utf-8"), rng)
        data = text.encode("utf-8", "surrogatepass")
        scene.write_bytes(data)
        command = rng.choice(commands)
        argv = arguments(command, scene, work / "out.png", rng)
        report(json.dumps({"mutant": i, "source": source.name, "argv": argv, "started": True}), flush=True)
        result = run_one(argv)
        problem = check(result, scene, data)
        report(json.dumps({"mutant": i, "problem": problem, "status": result["status"],
                           "stderr": result["stderr"] if problem else ""}), flush=True)
        if problem:
            broken += 1
            (work / f"broken_{i:05d}.yaml").write_bytes(data)
        else:
            scene.unlink()
    return broken


# ---- big scenes: the sizes the schema allows against a 4 GB machine (issue 26's classes) ----------

BIG_MEMORY = 4 * 10**9
"""Address space a big case runs in (``ulimit -v 4000000``, as the reports did)."""
BIG_CPU_SECONDS = 40
"""CPU seconds a big case may use: 20 s of both cores. CPU, not wall time: a busy machine does
not fail the run; past it the kernel stops the process with SIGXCPU, which counts as broken."""
BIG_COMMANDS = ("validate", "inspect", "inspect_json", "render")


def big_scene(rng: random.Random) -> str:
    """A scene at sizes a user may write and a machine may not hold: large pools, many entities,
    fine meshes, or a mix (each value within the schema's documented maxima)."""
    kind = rng.choice(("pool", "pool", "entities", "mesh", "mix"))
    lines = ["entities:"]
    if kind in ("pool", "mix"):
        for i in range(rng.choice((1, 1, 2, 5)) if kind == "pool" else 1):
            count = rng.choice((100_000, 500_000, 2_000_000, 5_000_000, 20_000_000, 50_000_000))
            lines += [f"  - name: pool{i}", f"    emitter: {{count: {count}, age: [0.5, 2], speed: [0, 2]}}",
                      "    forces: [{constant: [0, -9.8, 0]}]"]
    if kind in ("mesh", "mix"):
        segments = rng.choice((256, 1024, 2048, 4096))
        lines += ["  - name: ball", f"    mesh: {{primitive: sphere, segments: {segments}, rings: {segments}}}"]
    if kind == "entities":
        count = rng.choice((50_000, 100_001, 300_000, 1_000_000))
        lines += [f"  - {{name: e{i}}}" for i in range(count)]
    return "\n".join(lines) + "\n"


def big_arguments(command: str, scene: Path, out: Path, rng: random.Random) -> list[str]:
    time = rng.choice(("0", "0.05"))
    if command == "validate":
        return ["validate", str(scene)]
    if command in ("inspect", "inspect_json"):
        return ["inspect", str(scene), "--time", time] + (["--json"] if command == "inspect_json" else [])
    return ["render", str(scene), "--time", time, "--size", "32x32", "-o", str(out)]


def _big_limits() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (BIG_MEMORY, BIG_MEMORY))
    resource.setrlimit(resource.RLIMIT_CPU, (BIG_CPU_SECONDS, BIG_CPU_SECONDS))


def run_big_one(argv: list[str], scene: Path) -> dict:
    """One big case in a child process under the limits: its status, and why it broke the
    contract (exit 0, 1 or 2; no traceback; no signal; an exit 2 names file:line), if it did."""
    import subprocess

    try:
        child = subprocess.run([sys.executable, "-m", "ecs_anim.cli", *argv], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, cwd=ROOT, timeout=600, preexec_fn=_big_limits)
    except subprocess.TimeoutExpired:
        return {"status": None, "problem": "no result after 600 s", "stderr": ""}
    stderr = child.stderr[-2000:]
    problem = None
    if child.returncode < 0:
        problem = f"killed by {signal.Signals(-child.returncode).name}"
    elif child.returncode not in (0, 1, 2):
        problem = f"exit status {child.returncode}"
    elif "Traceback" in child.stderr:
        problem = "traceback"
    elif child.returncode == 2 and not re.search(re.escape(str(scene)) + r":\d+:", child.stderr):
        problem = "exit 2 without file:line"
    return {"status": child.returncode, "problem": problem, "stderr": stderr}


def run_big(count: int, seed: int, work: Path, commands=BIG_COMMANDS, report=print) -> int:
    """``count`` big cases seeded by ``seed`` in ``work``; returns how many broke the contract."""
    rng = random.Random(seed)
    broken = 0
    for i in range(count):
        scene = work / f"big{i:03d}.yaml"
        scene.write_text(big_scene(rng), encoding="utf-8")
        argv = big_arguments(rng.choice(commands), scene, work / "out.png", rng)
        report(json.dumps({"case": i, "argv": argv, "started": True}), flush=True)
        result = run_big_one(argv, scene)
        report(json.dumps({"case": i, **result}), flush=True)
        if result["problem"]:
            broken += 1
        else:
            scene.unlink()
    return broken


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", type=Path, required=True, help="folder for the mutants (kept when broken)")
    parser.add_argument("--commands", default=None, help=f"default {','.join(COMMANDS)} ({','.join(BIG_COMMANDS)} with --big)")
    parser.add_argument("--big", action="store_true", help="big scenes under a 4 GB, 40 CPU-second limit instead of mutants")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    if args.big:
        return 1 if run_big(args.count, args.seed, args.work, tuple((args.commands or ",".join(BIG_COMMANDS)).split(","))) else 0
    import resource

    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    resource.setrlimit(resource.RLIMIT_AS, (MUTANT_MEMORY if hard == resource.RLIM_INFINITY else min(MUTANT_MEMORY, hard), hard))
    return 1 if run(args.count, args.seed, args.work, tuple((args.commands or ",".join(COMMANDS)).split(","))) else 0


if __name__ == "__main__":
    sys.exit(main())
