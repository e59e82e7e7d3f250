"""Same seed, same bits? A small scene under emulated CPU settings, compared bit for bit.

Each setting runs in fresh processes with its own bed cache (nothing poured is shared):
``pymgran bed`` pours the seed-0 bed (8 x 6 cm, pymunk), then ``pymgran run`` drops a
5-bead rigid rod from 5 cm with the pymunk engine (to rest) and with ``--engine reference``
(0.1 s). The bed's positions and both tracks (t, pos of track.npz) are hashed (sha256 of
the raw float64 bytes) and compared with the first setting's. numba's compiled kernels
are kept per numba CPU setting (NUMBA_CPU_NAME, NUMBA_CPU_FEATURES): settings that do not
change numba's code generation share one compiled build (what they change, numpy's and
glibc's run-time dispatch, is chosen when the process runs, not when numba compiles).

The settings emulate other CPUs on this one: numba compiling for a generic x86-64
(NUMBA_CPU_NAME=generic, no feature flags), numpy's run-time SIMD dispatch held at its
X86_V2 baseline (NPY_DISABLE_CPU_FEATURES), glibc's libm told that AVX, AVX2 and FMA are
absent (GLIBC_TUNABLES=glibc.cpu.hwcaps=..., glibc >= 2.33 names), OpenBLAS's kernels (numpy's
matmul) for an SSE3-only core (OPENBLAS_CORETYPE=Prescott), another hash seed.
Writes OUT/repro.json and prints a markdown table.
Run:  python scenarios/repro_check.py --out /tmp/repro_check
      python scenarios/repro_check.py --settings default,all --engines pymunk --out /tmp/rc
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SCENE = ["--bed-width", "0.08", "--bed-depth", "0.06", "--n", "5", "--h0", "0.05", "--seed", "0"]
REFERENCE_T_MAX_S = "0.1"
NUMPY_OFF = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
GLIBC_OFF = "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-F16C,-BMI1,-BMI2,-AVX512F,-AVX512DQ,-AVX512VL"
#: the variables a setting may set; each run starts from the caller's environment without them
CPU_VARIABLES = (
    "NUMBA_CPU_NAME",
    "NUMBA_CPU_FEATURES",
    "NPY_DISABLE_CPU_FEATURES",
    "GLIBC_TUNABLES",
    "OPENBLAS_CORETYPE",
    "PYTHONHASHSEED",
)
SETTINGS = {
    "default": {},
    "default again": {},
    "PYTHONHASHSEED=1": {"PYTHONHASHSEED": "1"},
    "numba generic": {"NUMBA_CPU_NAME": "generic"},
    "numpy X86_V2": {"NPY_DISABLE_CPU_FEATURES": NUMPY_OFF},
    "glibc no AVX/FMA": {"GLIBC_TUNABLES": GLIBC_OFF},
    "OpenBLAS Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "all": {
        "NUMBA_CPU_NAME": "generic",
        "NPY_DISABLE_CPU_FEATURES": NUMPY_OFF,
        "GLIBC_TUNABLES": GLIBC_OFF,
        "OPENBLAS_CORETYPE": "Prescott",
        "PYTHONHASHSEED": "1",
    },
}
ENGINES = ("pymunk", "reference")


def digest(path: Path, keys: tuple[str, ...]) -> str:
    """sha256 over the named arrays of an npz, as little-endian float64 bytes."""
    h = hashlib.sha256()
    with np.load(path) as d:
        for k in keys:
            h.update(np.ascontiguousarray(d[k], dtype="<f8").tobytes())
    return h.hexdigest()


def _pymgran(args: list[str], env: dict) -> None:
    cmd = [sys.executable, "-c", "import sys; from pymgran.cli import main; sys.exit(main())", *args]
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def run_setting(overrides: dict, work: Path, engines=ENGINES) -> dict:
    """The bed's and each engine's track digests under one setting, in fresh processes."""
    work.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in CPU_VARIABLES}
    env.update(overrides, PYMGRAN_NO_PROGRESS="1", PYMGRAN_CACHE=str(work / "cache"))
    codegen = f"{overrides.get('NUMBA_CPU_NAME', 'host')}-{overrides.get('NUMBA_CPU_FEATURES', '')}"
    env["NUMBA_CACHE_DIR"] = str(work.parent / f"numba-{codegen}")
    out = {}
    t0 = time.perf_counter()
    _pymgran(["bed", *SCENE, "--out", str(work / "bed.npz")], env)
    out["bed"] = digest(work / "bed.npz", ("pos",))
    for engine in engines:
        extra = ["--t-max", REFERENCE_T_MAX_S] if engine == "reference" else []
        run = work / engine
        _pymgran(["run", *SCENE, "--engine", engine, *extra, "--no-video", "--overwrite", "--out", str(run)], env)
        out[engine] = digest(run / "track.npz", ("t", "pos"))
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def table(results: dict, engines=ENGINES) -> str:
    """Markdown: per setting, is each digest identical to the first setting's?"""
    first = next(iter(results.values()))
    cols = ["bed", *engines]
    lines = ["| setting | " + " | ".join(f"{c} identical?" for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for name, r in results.items():
        lines.append(f"| {name} | " + " | ".join("yes" if r[c] == first[c] else "NO" for c in cols) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--settings", default=",".join(SETTINGS), help="comma list of: " + ", ".join(SETTINGS))
    p.add_argument("--engines", default=",".join(ENGINES))
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    engines = tuple(a.engines.split(","))
    names = a.settings.split(",")
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        p.error(f"--settings: unknown {unknown}; allowed: {list(SETTINGS)}")
    out = Path(a.out)
    results = {}
    for i, name in enumerate(names):
        results[name] = run_setting(SETTINGS[name], out / f"s{i}", engines)
        print(name, results[name], flush=True)
    (out / "repro.json").write_text(json.dumps(results, indent=1))
    print(table(results, engines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
