"""Same seed, same bits under other CPU settings (scenarios/repro_check.py; docs/reproducibility.md).

The slow test pours a small bed and runs both engines in fresh processes, once as the machine
is and once with numba compiling for a generic x86-64, numpy's SIMD dispatch at its baseline,
OpenBLAS on an SSE3 core and another hash seed: the code that is ours must not depend on them.
glibc's libm dispatch (FMA or not) is left out: Chipmunk's and libm's sin/cos differ there,
which docs/reproducibility.md measures.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).parent.parent / "scenarios" / "repro_check.py"
spec = importlib.util.spec_from_file_location("repro_check", SCRIPT)
repro_check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(repro_check)


def test_the_digest_sees_one_ulp(tmp_path):
    pos = np.random.default_rng(0).uniform(0, 0.08, (50, 2))
    np.savez(tmp_path / "a.npz", pos=pos)
    np.savez(tmp_path / "b.npz", pos=pos.copy())
    pos[17, 1] = np.nextafter(pos[17, 1], 1.0)
    np.savez(tmp_path / "c.npz", pos=pos)
    a, b, c = (repro_check.digest(tmp_path / f"{k}.npz", ("pos",)) for k in "abc")
    assert a == b and a != c


def test_the_table_marks_what_differs():
    r = {"default": {"bed": "x", "pymunk": "y"}, "other": {"bed": "x", "pymunk": "z"}}
    lines = repro_check.table(r, ("pymunk",)).splitlines()
    assert lines[2] == "| default | yes | yes |" and lines[3] == "| other | yes | NO |"


@pytest.mark.slow
def test_our_code_gives_the_same_bits_on_another_cpu_setting(tmp_path):
    other = {k: v for k, v in repro_check.SETTINGS["all"].items() if k != "GLIBC_TUNABLES"}
    here = repro_check.run_setting({}, tmp_path / "here")
    there = repro_check.run_setting(other, tmp_path / "there")
    for key in ("bed", *repro_check.ENGINES):
        assert here[key] == there[key], f"{key}: the bits depend on {other}"


#: the fast tests that run the engines through whole runs and assert on what one run did:
#: where a test that bets on a chaotic outcome would pass on one machine and fail on another
RUN_TESTS = (
    "tests/run/test_simulate.py",
    "tests/physics/test_far_bed.py",
    "tests/engines/test_contract.py",
    "tests/engines/test_chipmunk.py",
    "tests/engines/test_rod_friction.py",
    "tests/run/observers/test_observers_guard.py",
    "tests/run/observers/test_observers_freeze.py",
)
#: the runtime dispatch of another CPU: glibc's libm without its AVX2/FMA builds (where pymunk's
#: rods part by a rounding, docs/reproducibility.md), numpy at its SSE baseline, OpenBLAS's SSE3
#: kernels, another hash seed (numba's codegen is left as it is: it changes no bit and costs a
#: recompilation of every kernel)
OTHER_CPU = {k: v for k, v in repro_check.SETTINGS["all"].items() if not k.startswith("NUMBA")}


@pytest.mark.slow
def test_the_run_tests_pass_under_another_cpu_setting(tmp_path):
    """The fast suite's run tests, in a fresh process under OTHER_CPU: a test that asserts a
    single chaotic outcome of this machine fails here before it fails on a user's."""
    import os
    import subprocess
    import sys

    root = Path(__file__).parent.parent
    env = {k: v for k, v in os.environ.items() if k not in repro_check.CPU_VARIABLES}
    env.update(OTHER_CPU, PYMGRAN_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x", *RUN_TESTS],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, f"under {OTHER_CPU}:\n{proc.stdout[-3000:]}\n{proc.stderr[-2000:]}"
    assert " passed" in proc.stdout.splitlines()[-1]
