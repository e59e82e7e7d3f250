"""Seed means of two run tables, scene by scene: does B give the same y_F and tilt as A?

    python scenarios/compare_means.py A.csv[@COLUMN=VALUE] B.csv[@COLUMN=VALUE] [--names a,b]

A table is a sweep's CSV (``pymgran sweep``: its ok rows) or a paired table of
scenarios/numerics_pair.py or freeze_bias.py (``@numerics=pymunk:1e-4/60`` picks one arm's
rows). Rows are grouped into the screening scenes (pymgran.study.paired.SCENES: the bead, the
15 x 1 jet, the rods of 15) by their intruder; other intruders are left out. Per scene: the runs,
the seed mean of y_F and of the final tilt (rods) with its standard error (sample sd /
sqrt(runs)), the difference B - A with the combined standard error sqrt(se_A^2 + se_B^2) and
that difference in those errors, and the runs flagged wall-limited. The two tables need not
share beds (different bed sizes have different beds): the comparison is of means, not pairs.
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys

import numpy as np

from pymgran.study.paired import SCENES


def scene_label(row: dict) -> str | None:
    """The screening scene a row's intruder is (paired tables name it; sweep tables give the intruder)."""
    if row.get("scene") in SCENES:
        return row["scene"]

    def num(key):
        v = row.get(key) or row.get(key.split(".")[-1])
        return None if v in (None, "", "None") else int(float(v))

    kind = row.get("intruder.kind") or row.get("intruder")
    for label, kw in SCENES.items():
        if kw["kind"] != kind:
            continue
        if kind == "jet" and (num("intruder.rows"), num("intruder.columns")) == (kw["rows"], kw["columns"]):
            return label
        if kind != "jet" and num("intruder.n") == kw["n"]:
            return label
    return None


def read_table(spec: str) -> list[dict]:
    """The ok rows of PATH[@COLUMN=VALUE]."""
    path, _, pick = spec.partition("@")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if pick:
        col, _, value = pick.partition("=")
        if rows and col not in rows[0]:
            raise SystemExit(f"compare_means: {path} has no column {col!r} (for @{pick})")
        rows = [r for r in rows if r[col] == value]
    return [
        r for r in rows if r.get("status", "ok") == "ok" and not str(r.get("stop_reason", "")).startswith("unstable")
    ]


def mean_se(values) -> tuple[float, float, int]:
    v = np.array([float(x) for x in values if x not in (None, "", "None")], float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan, len(v)


def flagged(row: dict) -> bool:
    value = row.get("reached_wall", row.get("wall_limited", ""))
    return str(value).lower() in ("1", "true")


def compare(a_rows, b_rows, names=("a", "b")) -> list[str]:
    """The markdown table's lines."""
    a_name, b_name = names
    lines = [
        f"| scene | runs {a_name} / {b_name} | y_F {a_name} (cm) | y_F {b_name} (cm) | {b_name} - {a_name} (cm) "
        f"| in standard errors | tilt {a_name} / {b_name} (deg) | wall-limited {a_name} / {b_name} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label in SCENES:
        a = [r for r in a_rows if scene_label(r) == label]
        b = [r for r in b_rows if scene_label(r) == label]
        if not a and not b:
            continue
        ya, sa, na = mean_se(r["final_depth_m"] for r in a)
        yb, sb, nb = mean_se(r["final_depth_m"] for r in b)
        d, sd = yb - ya, math.hypot(sa, sb)
        tilt = ""
        if label.startswith(("rigid", "flexible")):
            (ta, tsa, _), (tb, tsb, _) = (mean_se(r["final_tilt_deg"] for r in x) for x in (a, b))
            tilt = f"{ta:.1f} +- {tsa:.1f} / {tb:.1f} +- {tsb:.1f}"
        lines.append(
            f"| {label} | {na} / {nb} | {100 * ya:.2f} +- {100 * sa:.2f} | {100 * yb:.2f} +- {100 * sb:.2f} "
            f"| {100 * d:+.2f} +- {100 * sd:.2f} | {d / sd:+.1f} | {tilt} | {sum(map(flagged, a))} / {sum(map(flagged, b))} |"
        )
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="the first table, PATH[@COLUMN=VALUE]")
    ap.add_argument("b", help="the second table, PATH[@COLUMN=VALUE]")
    ap.add_argument("--names", default="a,b", help="the two tables' names in the header (default: a,b)")
    args = ap.parse_args(argv)
    names = args.names.split(",")
    if len(names) != 2:
        ap.error("--names: two names, comma-separated")
    print("\n".join(compare(read_table(args.a), read_table(args.b), tuple(names))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
