"""Rewrite the README's headline block from a real run of the headline scene.

Runs ``pymgran run`` as a user does (the headline scene: a rigid rod of 15 from H0 = 0.15 m
on the default bed, seed 0, into its default folder with its renders; ``--out DIR``: into
DIR, without renders), times the whole command, reads the run's result.json and replaces
the text between ``<!-- headline:start -->`` and ``<!-- headline:end -->`` of README.md
(``--readme PATH``) with what the run gave; the rest of the file is left as it is.
``--quick`` is a smoke test (a rod of 5 on an 8 x 6 cm bed: not the headline), refused on
the repository's own README.
Run:  python scenarios/readme_numbers.py              (a few minutes of CPU; --overwrite: replace the run)
      python scenarios/readme_numbers.py --quick --out /tmp/q --readme /tmp/README.md
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- headline:start -->", "<!-- headline:end -->"
QUICK = ["--n", "5", "--bed-width", "0.08", "--bed-depth", "0.06", "--h0", "0.05", "--fast"]


def run_headline(extra: list[str]) -> tuple[str, dict, float, bool]:
    """Run ``pymgran run EXTRA`` in a fresh interpreter: (its summary line, result.json, wall s,
    whether it poured a bed: a new file in the bed cache)."""
    from pymgran.bed.bed import cache_dir

    cached = set(cache_dir().glob("*")) if cache_dir().exists() else set()
    cmd = [sys.executable, "-c", "import sys; from pymgran.cli import main; sys.exit(main())", "run", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall_s = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"readme_numbers: pymgran run exited {proc.returncode}: {proc.stderr.strip()[-500:]}")
    summary = next(ln for ln in proc.stdout.splitlines() if ": final depth " in ln)
    wrote = next(ln for ln in proc.stdout.splitlines() if ln.startswith("wrote "))
    result = Path(next(p for p in wrote[len("wrote ") :].split(", ") if p.endswith("result.json")))
    poured = bool(set(cache_dir().glob("*")) - cached)
    return summary, json.loads(result.read_text()), wall_s, poured


def block(
    summary: str, res: dict, command: str, wall_s: float, poured: bool, renders: bool, date: str, cores: int | None
) -> str:
    """The headline block's text (markers included) from a run's summary line and result.json."""
    tilt = "-" if res["final_tilt_deg"] is None else f"{res['final_tilt_deg']:.1f} deg ({res['turn_side']})"
    limited = [w for w, flag in (("floor", res["reached_floor"]), ("wall", res["reached_wall"])) if flag]
    return "\n".join(
        [
            START,
            f"`{command}` printed (measured {date} with pymgran {res['pymgran_version']} on a "
            f"{cores or '?'}-core machine; `python scenarios/readme_numbers.py` regenerates this block):",
            "",
            "```",
            summary,
            "```",
            "",
            f"- final depth y_F **{res['final_depth_m'] * 100:.2f} cm**, deepest point "
            f"{res['final_depth_max_m'] * 100:.2f} cm, tilt {tilt}",
            f"- stopped at {res['stop_time_s'] * 1000:.0f} ms ({res['stop_reason']}; at rest: {res['at_rest']}; "
            f"floor- or wall-limited: {', '.join(limited) or 'no'})",
            f"- {res['steps']} steps of {res['dt_s']:g} s; bed {res['bed_particles']} grains, phi {res['phi']:.3f}",
            f"- the run {res['wall_time_s']:.0f} s of wall; the whole command {wall_s:.0f} s "
            f"({'the bed poured' if poured else 'the bed from the cache'}{', the renders' if renders else ''})",
            END,
        ]
    )


def rewrite(text: str, new_block: str) -> str:
    """README text with the headline block replaced; exactly one block must be there."""
    pattern = re.compile(re.escape(START) + ".*?" + re.escape(END), re.S)
    if len(pattern.findall(text)) != 1:
        raise SystemExit(f"readme_numbers: the README needs exactly one {START} ... {END} block")
    return pattern.sub(lambda _: new_block, text)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--readme", default=str(ROOT / "README.md"), help="the README to rewrite (default: the repository's)"
    )
    p.add_argument("--out", help="run folder (default: the run's default folder, with its renders)")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in the folder")
    p.add_argument("--quick", action="store_true", help="smoke test: a rod of 5 on an 8 x 6 cm bed (not the headline)")
    args = p.parse_args(argv)
    readme = Path(args.readme)
    if args.quick and readme.resolve() == (ROOT / "README.md").resolve():
        p.error("--quick writes a smoke test's numbers: give --readme another file, not the repository's README")
    text = readme.read_text()
    rewrite(text, "")  # the block is there before minutes are spent on the run
    extra = (
        (QUICK if args.quick else [])
        + (["--out", args.out] if args.out else [])
        + (["--overwrite"] if args.overwrite else [])
    )
    summary, res, wall_s, poured = run_headline(extra)
    command = " ".join(["pymgran run", *extra])
    today = datetime.date.today().isoformat()
    new = rewrite(text, block(summary, res, command, wall_s, poured, not args.out, today, os.cpu_count()))
    readme.write_text(new)
    print(f"readme_numbers: rewrote the headline block of {readme} ({summary})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
