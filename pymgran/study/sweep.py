"""Sweeps: a grid of Scenes run in parallel, one CSV row per run, streamed as runs finish.

    pymgran sweep SPEC.toml --out results.csv [--workers N | --scheduler tcp://HOST:PORT]
                  [--keep-runs] [--dry-run]

The spec (TOML)
---------------
::

    [base]                      # overrides of the default Scene, in the Scene's JSON layout
    engine = "pymunk"
    [base.cell]
    width_m = 0.08
    [base.bed]
    depth_m = 0.06
    [base.run]
    t_max_s = 1.0

    [grid]                      # dotted scene paths -> lists; every combination is one scene
    "intruder.kind" = ["rigid", "flexible"]
    "intruder.n" = [1, 5, 10]
    "bed.seed" = [0, 1, 2, 3, 4]

    [[cases]]                   # more scenes that are not part of the grid product:
    "intruder.kind" = "jet"     #   base + these overrides; a list is an axis of the
    "intruder.rows" = 25        #   case's own small grid, a single value is fixed
    "intruder.columns" = [1, 2, 3]
    "bed.seed" = [0, 1]

Keys of [grid] and [[cases]] may be written quoted ("intruder.n") or as TOML
dotted keys (intruder.n) or as sub-tables ([grid.intruder]); all mean the same
path. A single value in [grid] is taken as a one-value list. A relative
``bed.file`` is relative to the spec's folder.

The whole list of scenes is built and validated before anything runs: a bad key
or value is a SceneError naming the key and the combination (exit code 2). Only
values are checked then; whether a run succeeds (a ``bed.file`` that does not
exist, an unstable run) shows when it runs: such a run becomes a row with
``status = error`` and the sweep goes on. Scenes that come out identical (same
hash) are run once.

The CSV
-------
One line per run, in the order runs finish, with a fixed header:
``scene_hash, scene_name, status`` (ok | error), one column per grid / case
parameter (named by its dotted path, the scene's resolved value), then every
scalar of result.json (:data:`RESULT_COLUMNS`; the scene's own identity columns
``engine, intruder, n, rows, columns, h0_m, seed`` are filled on error rows
too), ``extra`` (a JSON object of any result scalar this list does not name yet,
usually empty), and last ``error`` (``ExceptionType: message``, one line; empty
when ok).
Empty cell = None (e.g. the tilt of a jet); booleans are ``true`` / ``false``;
floats are written in full precision (Python repr).

Each row is written with one write, flushed and fsync'ed, so a killed sweep
leaves only complete rows (at most a partial last line, which the next run
drops). Running the same sweep again with the same ``--out`` skips every scene
that has an ``ok`` row; scenes whose row says ``error`` are run again (their old
row is removed first, so each scene has one row in the end). Rows of scenes that
are not in the spec are kept. A CSV with another column set (another spec) is
refused: write to another file. While a sweep writes a CSV it holds a lock on
the hidden file ``.<name>.lock`` next to it, so two sweeps cannot write the same
table.

Where runs go
-------------
Through pymgran/study/executor.py: by default on ``--workers`` local processes
(default ``os.cpu_count()``; 1: in the sweep's own process). With ``--scheduler
ADDRESS`` the same tasks go to a running dask.distributed cluster; its workers
need pymgran installed, and with ``--keep-runs`` a file system shared with the
machine that runs the sweep. Beds are settled in the workers and cached in each
worker's bed cache (``$PYMGRAN_CACHE/beds/``, default ``~/.cache/pymgran/beds/``).
``--keep-runs`` writes each run's folder (result.json, track.csv, scene.json) to
``<out stem>_runs/<scene hash>/``.

Exit code: 0 when every scene has an ok row, 1 when some runs failed (see their
``error``), 2 for a bad spec.
"""

from __future__ import annotations

import itertools
import json
import os
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..model.errors import SceneError
from ..run.tables import ResultsTable, SweepError, read_rows  # noqa: F401 - the sweep's table, re-exported
from .executor import run_tasks

#: the scalars of result.json (pymgran/run/simulate.py), in their order there; the
#: scene itself is in the scene_hash column, frames are never captured in a sweep.
#: A scalar of result.json that is not listed here is not lost: it goes into the
#: ``extra`` column (JSON); add it here to give it a column of its own.
RESULT_COLUMNS = (
    "engine",
    "intruder",
    "n",
    "rows",
    "columns",
    "h0_m",
    "seed",
    "final_depth_m",
    "final_depth_max_m",
    "final_tilt_deg",
    "turn_side",
    "at_rest",
    "reached_floor",
    "reached_wall",
    "wall_gap_min_m",
    "floor_grains_moved",
    "wall_grains_moved",
    "stop_reason",
    "stop_time_s",
    "rest_window_s",
    "rest_displacement_max_m",
    "rest_speed_m_s",
    "sim_time_s",
    "steps",
    "dt_s",
    "wall_time_s",
    "bed_particles",
    "phi",
    "surface_y_m",
    "impact_speed_m_s",
    "fall_time_s",
    "max_joint_drift",
    "frozen_fraction_mean",
    "pymgran_version",
)
#: result columns that are known from the scene alone (filled on error rows too)
SCENE_COLUMNS = ("engine", "intruder", "n", "rows", "columns", "h0_m", "seed")
LEAD_COLUMNS = ("scene_hash", "scene_name", "status")
EXTRA_COLUMN = "extra"
ERROR_COLUMN = "error"
MAX_ERROR_CHARS = 2000


# -- the spec ------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    """One run of a sweep: a scene, its hash (the row's key) and its parameter values."""

    scene: object  # pymgran.model.scene.Scene
    hash: str
    name: str
    params: dict


@dataclass(frozen=True)
class Sweep:
    """An expanded spec: the tasks in order and the parameter columns."""

    tasks: tuple
    param_columns: tuple

    @property
    def columns(self) -> tuple:
        return columns_for(self.param_columns)


def columns_for(param_columns) -> tuple:
    """The CSV header of a sweep with these parameter columns."""
    tail = RESULT_COLUMNS + (EXTRA_COLUMN, ERROR_COLUMN)
    params = tuple(p for p in param_columns if p not in LEAD_COLUMNS + tail)
    return LEAD_COLUMNS + params + tail


def load_spec(path) -> dict:
    """Read a sweep spec TOML file into a dict (SceneError on an unreadable or invalid file)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as exc:
        raise SceneError(f"sweep spec {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"sweep spec {path} is not valid TOML: {exc}") from None


def _flatten(table: dict, prefix: str = "") -> dict:
    """{"bed": {"seed": [0, 1]}, "drop.h0_m": 0.1} -> {"bed.seed": [0, 1], "drop.h0_m": 0.1}."""
    flat = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, path + "."))
        else:
            flat[path] = value
    return flat


def _check_path(path: str, template: dict, where: str) -> None:
    """A dotted path must name one field of the Scene's JSON layout."""
    node = template
    parts = path.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            here = ".".join(parts[:i]) or "scene"
            allowed = ", ".join(node) if isinstance(node, dict) else "none (it is a value)"
            raise SceneError(f"sweep spec {where}: unknown scene key {path!r} ({here} has fields {allowed})")
        node = node[part]
    if isinstance(node, dict):
        raise SceneError(f"sweep spec {where}: {path!r} is a section; give one of its fields ({', '.join(node)})")


def _axes(table, where: str, template: dict, *, lists_only: bool) -> tuple[dict, dict, list]:
    """Split a flattened table into (fixed values, axes of lists, the paths in their order)."""
    if not isinstance(table, dict):
        raise SceneError(f"sweep spec {where} must be a table")
    fixed, axes = {}, {}
    for path, value in _flatten(table).items():
        _check_path(path, template, where)
        if isinstance(value, list):
            if not value:
                raise SceneError(f"sweep spec {where}: {path!r} is an empty list")
            axes[path] = value
        elif lists_only:
            axes[path] = [value]
        else:
            fixed[path] = value
    return fixed, axes, list(_flatten(table))


def _nest(flat: dict) -> dict:
    out: dict = {}
    for path, value in flat.items():
        node = out
        *heads, last = path.split(".")
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = value
    return out


def _get(d: dict, path: str):
    for part in path.split("."):
        d = d[part]
    return d


def expand(spec: dict, base_dir=None) -> Sweep:
    """All the scenes of a spec, validated; SceneError names the bad key and combination.

    base_dir: the folder a relative ``bed.file`` is taken from (the spec's folder)."""
    from ..model.scene import Scene, law_pour

    if not isinstance(spec, dict):
        raise SceneError("sweep spec must be a table")
    unknown = sorted(set(spec) - {"base", "grid", "cases"})
    if unknown:
        raise SceneError(f"sweep spec has unknown table(s) {', '.join(unknown)}; allowed: base, grid, cases")
    template = Scene().to_dict()
    base = spec.get("base", {})
    if not isinstance(base, dict):
        raise SceneError("sweep spec [base] must be a table")
    base_flat = _flatten(base)
    for path, value in base_flat.items():
        _check_path(path, template, "[base]")
        if isinstance(value, list):
            raise SceneError(f"sweep spec [base]: {path!r} is a list; lists of values belong in [grid] or [[cases]]")

    groups = []  # (where, fixed, axes)
    if "grid" in spec or "cases" not in spec:
        groups.append(("[grid]", *_axes(spec.get("grid", {}), "[grid]", template, lists_only=True)))
    cases = spec.get("cases", [])
    if not isinstance(cases, list):
        raise SceneError("sweep spec: cases must be an array of tables ([[cases]])")
    for i, case in enumerate(cases, 1):
        groups.append((f"[[cases]] #{i}", *_axes(case, f"[[cases]] #{i}", template, lists_only=False)))

    param_columns = []
    for _, fixed, axes, order in groups:
        for path in order:
            if path not in param_columns:
                param_columns.append(path)

    tasks, seen = [], set()
    for where, fixed, axes, _ in groups:
        names = list(axes)
        for combo in itertools.product(*(axes[n] for n in names)):
            flat = {**base_flat, **fixed, **dict(zip(names, combo))}
            if "bed.pour_glass" in flat and "bed.pour_glass" not in fixed and "bed.pour_glass" not in names:
                old_law = template["glass"]["law"]
                flat["bed.pour_glass"] = law_pour(flat["bed.pour_glass"], old_law, flat.get("glass.law", old_law))
            file = flat.get("bed.file")
            if isinstance(file, str) and base_dir is not None and not os.path.isabs(file):
                flat["bed.file"] = str((Path(base_dir) / file).resolve())
            try:
                scene = Scene.from_dict(_nest(flat))
                if not any(k.startswith("materials.") for k in flat):  # the law's own calibrated betas
                    scene = scene.with_glass_calibration(template["glass"]["law"], template["engine"])
            except SceneError as exc:
                what = ", ".join(f"{n} = {v!r}" for n, v in zip(names, combo))
                raise SceneError(f"sweep spec {where}" + (f" ({what})" if what else "") + f": {exc}") from None
            h = scene.hash()
            if h in seen:
                continue
            seen.add(h)
            d = scene.to_dict()
            tasks.append(Task(scene, h, scene.name, {p: _get(d, p) for p in param_columns}))
    return Sweep(tuple(tasks), tuple(param_columns))


def load_sweep(path) -> Sweep:
    """load_spec + expand, relative paths taken from the spec's folder."""
    return expand(load_spec(path), base_dir=Path(path).resolve().parent)


# -- one run (in a worker) -----------------------------------------------------


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text if len(text) <= MAX_ERROR_CHARS else text[: MAX_ERROR_CHARS - 3] + "..."


def _scene_columns(scene_dict: dict) -> dict:
    it = scene_dict["intruder"]
    return {
        "engine": scene_dict["engine"],
        "intruder": it["kind"],
        "n": it["n"],
        "rows": it["rows"],
        "columns": it["columns"],
        "h0_m": scene_dict["drop"]["h0_m"],
        "seed": scene_dict["bed"]["seed"],
    }


def _base_row(payload: dict) -> dict:
    return {
        "scene_hash": payload["hash"],
        "scene_name": payload["name"],
        **payload["params"],
        **_scene_columns(payload["scene"]),
    }


def error_row(payload: dict, exc: BaseException) -> dict:
    """The row of a run that failed with exc."""
    return {**_base_row(payload), "status": "error", ERROR_COLUMN: _one_line(exc)}


def run_task(payload: dict) -> dict:
    """Run one scene (a plain-data payload, so that it travels to any worker) and
    return its row; an exception of the run becomes a row with status error."""
    row = _base_row(payload)
    try:
        from ..model.scene import Scene
        from ..run.simulate import simulate

        scene = Scene.from_dict(payload["scene"])
        if scene.hash() != payload["hash"]:
            raise SweepError(
                f"the scene changed on its way to the worker (hash {scene.hash()}, "
                f"expected {payload['hash']}): different pymgran versions?"
            )
        result = simulate(scene, payload.get("run_dir"), progress=False)
    except Exception as exc:  # the sweep goes on; the row says what went wrong
        return {**row, "status": "error", ERROR_COLUMN: _one_line(exc)}
    row.update({k: result.get(k) for k in RESULT_COLUMNS})
    extra = {
        k: v
        for k, v in result.items()
        if k not in RESULT_COLUMNS and k != "scene_hash" and (v is None or isinstance(v, (bool, int, float, str)))
    }
    row.update(status="ok", **{EXTRA_COLUMN: json.dumps(extra, sort_keys=True) if extra else None, ERROR_COLUMN: None})
    return row


def _payload(task: Task, runs_dir) -> dict:
    return {
        "scene": task.scene.to_dict(),
        "hash": task.hash,
        "name": task.name,
        "params": dict(task.params),
        "run_dir": None if runs_dir is None else str(Path(runs_dir) / task.hash),
    }


# -- the sweep -----------------------------------------------------------------


@dataclass
class Summary:
    scenes: int
    skipped: int
    ok: int = 0
    errors: int = 0
    wall_s: float = 0.0

    @property
    def ran(self) -> int:
        return self.ok + self.errors


def limit_words(row: dict) -> list[str]:
    """Short words for a result the cell limited or that did not end at rest (a row or result.json)."""
    words = []
    if row.get("reached_floor"):
        words.append("floor-limited")
    if row.get("reached_wall"):
        words.append("wall-limited")
    if row.get("at_rest") is False:
        words.append(f"never came to rest (stopped on {row.get('stop_reason')})")
    return words


def row_line(row: dict, done: int, total: int) -> str:
    """The line a sweep prints when a scene finishes: name, y_F, wall time, n done of N, limits."""
    head = f"sweep: {done}/{total} {row.get('scene_name')}"
    if row.get("status") != "ok":
        return f"{head}: error: {row.get(ERROR_COLUMN)}"
    depth, wall = row.get("final_depth_m"), row.get("wall_time_s")
    text = f"{head}: y_F {depth * 100:.2f} cm, {wall:.1f} s wall"
    words = limit_words(row)
    return text + (f"; {', '.join(words)}" if words else "")


def run_sweep(
    sweep: Sweep,
    out,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    keep_runs: bool = False,
    progress: bool = True,
    on_row=None,
) -> Summary:
    """Run every task of the sweep that has no ok row in ``out`` yet; rows stream into it.

    on_row(row, done, total): called as each run finishes (``pymgran sweep`` prints row_line)."""
    from ..model.progress import progress_bar

    out = Path(out)
    runs_dir = out.resolve().with_name(out.stem + "_runs") if keep_runs else None
    t0 = time.perf_counter()
    with ResultsTable(out, sweep.columns, retry={t.hash for t in sweep.tasks}) as table:
        todo = [t for t in sweep.tasks if t.hash not in table.done]
        summary = Summary(scenes=len(sweep.tasks), skipped=len(sweep.tasks) - len(todo))
        if not todo:
            return summary
        payloads = [_payload(t, runs_dir) for t in todo]
        results = run_tasks(
            run_task,
            payloads,
            workers=workers,
            scheduler=scheduler,
            keys=[f"pymgran-sweep-{p['hash']}" for p in payloads],
        )
        rows = (res if exc is None else error_row(payloads[i], exc) for i, res, exc in results)
        bar = progress_bar(total=len(todo), desc="sweep", unit="run") if progress else _NoBar()
        with bar:
            try:
                for row in rows:
                    table.append(row)
                    if row["status"] == "ok":
                        summary.ok += 1
                    else:
                        summary.errors += 1
                    bar.update(1)
                    if on_row is not None:
                        on_row(row, summary.ran, len(todo))
                    bar.set_postfix_str(f"{summary.errors} failed" if summary.errors else "", refresh=False)
            finally:
                results.close()
    summary.wall_s = time.perf_counter() - t0
    return summary


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        pass

    def set_postfix_str(self, *a, **k):
        pass
