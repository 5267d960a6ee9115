"""The mutation fuzzer (tests/fuzz_scenes.py) over the shipped scenes: no traceback, hang, signal,
exit status other than 0 and 2, exit 2 without file:line, or changed scene, in any mutant.

ECS_ANIM_FUZZ_MUTANTS sets how many mutants run (default 300, about half a minute), and
ECS_ANIM_FUZZ_SEED the seed (default 12); ``pytest -m slow`` runs 3,000 more with other seeds.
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


def run_fuzzer(count: int, seed: int, work) -> None:
    commands = "validate,inspect,inspect_json" + (",render" if _gl_available() else "")
    process = subprocess.run([sys.executable, str(FUZZER), "--count", str(count), "--seed", str(seed),
                              "--work", str(work), "--commands", commands],
                             capture_output=True, text=True, cwd=ROOT, timeout=60 + 3 * count)
    records = [json.loads(line) for line in process.stdout.splitlines() if line.startswith("{")]
    started = [r for r in records if r.get("started")]
    finished = [r for r in records if not r.get("started")]
    if process.returncode < 0:  # a signal killed the fuzzer: the mutant that was running did it
        last = started[-1]
        pytest.fail(f"mutant {last['mutant']} ({last['source']}) killed the process with "
                    f"{signal.Signals(-process.returncode).name}: ecs-anim {' '.join(last['argv'])}")
    broken = [r for r in finished if r["problem"]]
    report = "\n\n".join(f"mutant {r['mutant']} (kept in {work}/broken_{r['mutant']:05d}.yaml): {r['problem']}\n"
                         f"{r['stderr']}" for r in broken[:5])
    assert not broken, f"{len(broken)} of {len(finished)} mutants broke the contract:\n{report}"
    assert len(finished) == count, f"the fuzzer stopped after {len(finished)} of {count} mutants:\n{process.stderr[-2000:]}"
    statuses = {r["status"] for r in finished}
    assert statuses == {0, 2}, f"mutants must both pass and fail validation to test anything, got {statuses}"


def test_mutants_of_the_shipped_scenes_keep_the_contract(tmp_path):
    count = int(os.environ.get("ECS_ANIM_FUZZ_MUTANTS", "300"))
    seed = int(os.environ.get("ECS_ANIM_FUZZ_SEED", "12"))
    run_fuzzer(count, seed, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [101, 202, 303])
def test_many_more_mutants_keep_the_contract(seed, tmp_path):
    run_fuzzer(1000, seed, tmp_path)


def test_the_mutator_is_seeded_and_mutates():
    sys.path.insert(0, str(FUZZER.parent))
    import fuzz_scenes
    import random

    text = (ROOT / "scenes" / "bounce.yaml").read_text()
    first = [fuzz_scenes.mutate(text, random.Random(5)) for _ in range(3)]
    assert first == [fuzz_scenes.mutate(text, random.Random(5)) for _ in range(3)], "same seed, same mutants"
    many = {fuzz_scenes.mutate(text, random.Random(seed)) for seed in range(50)}
    assert text not in many or len(many) > 40, "almost every mutant differs from the scene and from the others"
