"""The mutation fuzzer (tests/fuzz_scenes.py) over the shipped scenes: no traceback, hang, signal,
exit status other than 0 and 2, exit 2 without file:line, or changed scene, in any mutant.

ECS_ANIM_FUZZ_MUTANTS sets how many mutants the default run tries (100, fixed seed 12: about
15 s). ``pytest -m slow`` runs 1,500 more and 8 big scenes under a 4 GB limit with seeds drawn
fresh each run; each prints its seed, and ECS_ANIM_FUZZ_SEED=N replays it::

    ECS_ANIM_FUZZ_SEED=123 python -m pytest -m slow tests/test_fuzz.py
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from conftest import ROOT

FUZZER = ROOT / "tests" / "fuzz_scenes.py"


def _gl_available() -> bool:
    try:
        from ecs_anim.systems.render import gfx

        gfx.create_headless_context().release()
        return True
    except Exception:  # noqa: BLE001 - no EGL here: the render command is left out, not failed
        return False


def fresh_seed(offset: int = 0) -> int:
    """ECS_ANIM_FUZZ_SEED (plus ``offset``) to replay a run, else a seed never drawn before; printed
    so that a failure names it (pytest shows a failing test's output)."""
    given = os.environ.get("ECS_ANIM_FUZZ_SEED")
    seed = int(given) + offset if given else int.from_bytes(os.urandom(4), "little")
    print(f"fuzz seed {seed} (replay: ECS_ANIM_FUZZ_SEED={seed - offset} python -m pytest -m slow tests/test_fuzz.py)")
    return seed


def run_fuzzer(count: int, seed: int, work, big: bool = False) -> None:
    commands = ("validate,inspect,inspect_json" if not big else "validate,inspect_json") + (
        ",render" if _gl_available() else "")
    process = subprocess.run([sys.executable, str(FUZZER), "--count", str(count), "--seed", str(seed),
                              "--work", str(work), "--commands", commands, *(["--big"] if big else [])],
                             capture_output=True, text=True, cwd=ROOT, timeout=60 + (600 if big else 3) * count)
    records = [json.loads(line) for line in process.stdout.splitlines() if line.startswith("{")]
    started = [r for r in records if r.get("started")]
    finished = [r for r in records if not r.get("started")]
    what = "case" if big else "mutant"
    if process.returncode < 0:  # a signal killed the fuzzer: the mutant that was running did it
        last = started[-1]
        pytest.fail(f"seed {seed}: {what} {last[what]} ({last.get('source', 'a big scene')}) killed the process with "
                    f"{signal.Signals(-process.returncode).name}: ecs-anim {' '.join(last['argv'])}")
    broken = [r for r in finished if r["problem"]]
    kept = "big{:03d}.yaml" if big else "broken_{:05d}.yaml"
    report = "\n\n".join(f"{what} {r[what]} (kept in {work}/{kept.format(r[what])}): {r['problem']}\n"
                         f"{r['stderr']}" for r in broken[:5])
    assert not broken, f"seed {seed}: {len(broken)} of {len(finished)} {what}s broke the contract:\n{report}"
    assert len(finished) == count, (f"seed {seed}: the fuzzer stopped after {len(finished)} of {count} {what}s:\n"
                                    f"{process.stderr[-2000:]}")
    statuses = {r["status"] for r in finished}
    if not big:
        assert statuses == {0, 2}, f"mutants must both pass and fail validation to test anything, got {statuses}"


def test_mutants_of_the_shipped_scenes_keep_the_contract(tmp_path):
    count = int(os.environ.get("ECS_ANIM_FUZZ_MUTANTS", "100"))
    run_fuzzer(count, 12, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("run", [0, 1])
def test_many_more_mutants_with_fresh_seeds_keep_the_contract(run, tmp_path):
    run_fuzzer(750, fresh_seed(run), tmp_path)


@pytest.mark.slow
def test_big_scenes_with_a_fresh_seed_keep_the_contract_under_4_gb(tmp_path):
    """Issue 26's classes: pools of up to 50M particles, up to 1M entities, 4096 x 4096 spheres,
    through validate, inspect --json and render, each under a 4 GB address space and 40 CPU
    seconds: exit 0, 1 or 2, no traceback, no signal, an exit 2 located."""
    if not sys.platform.startswith("linux"):
        pytest.skip("address-space and CPU limits (setrlimit)")
    run_fuzzer(8, fresh_seed(), tmp_path, big=True)


def test_the_mutator_is_seeded_and_mutates():
    sys.path.insert(0, str(FUZZER.parent))
    import fuzz_scenes
    import random

    text = (ROOT / "scenes" / "bounce.yaml").read_text()
    first = [fuzz_scenes.mutate(text, random.Random(5)) for _ in range(3)]
    assert first == [fuzz_scenes.mutate(text, random.Random(5)) for _ in range(3)], "same seed, same mutants"
    many = {fuzz_scenes.mutate(text, random.Random(seed)) for seed in range(50)}
    assert text not in many or len(many) > 40, "almost every mutant differs from the scene and from the others"
