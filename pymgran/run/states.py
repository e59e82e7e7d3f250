"""The states file of a run (``RUN_DIR/states.npz``): its format, writer and reader.

Frame capture (:mod:`pymgran.run.observers.frames`) writes it and rendering
(:mod:`pymgran.render`) reads it; both import this module only, so the format
is defined here and nowhere else.  A compressed numpy ``.npz`` (``np.load``
reads it). Format 2 stores the bead positions compactly, losslessly to 0.5
micrometre: ``pos_delta_um`` holds them in whole micrometres, frame 0 as is and
every later frame as its change from the frame before (a resting grain: zeros,
which the compression all but removes); :func:`decode_positions` (np.cumsum x
1e-6) gives ``pos`` back, in memory (F x n x 2 float32: 29 MB for 2000 frames
of 1800 beads). Measured on a 25 x 5 jet on a 12 x 8 cm bed (560 beads, ~840
frames at 1000 Hz): 4.5 kB per frame in format 1 (float32, uncompressed; 3.77
MB), 0.77 kB in format 2 (0.65 MB, the full-rate intruder included). Format 1
files (a plain float32 ``pos``, memory-mapped when read) are still read. Keys:

==================  ==================  =========================================
key                 shape / dtype        meaning
==================  ==================  =========================================
``t``               (F,) float64         time of each frame, s (t = 0: impact start)
``pos_delta_um``    (F, n, 2) int32      bead centres, um, y up, frame 0 absolute,
                                         then frame-to-frame changes (format 1:
                                         ``pos`` (F, n, 2) float32, m); the
                                         ``n_bed`` bed grains first, then the
                                         intruder's beads (bead ``n_bed`` = a
                                         rod's tip)
``intruder_t``,     (S,) float64,        the intruder alone at every sample of the
``intruder_delta_`` (S, k, 2) int32      run (sample_hz, the full rate), s, and
``um``                                   um as pos_delta_um; the frames above
                                         are at capture_hz
``radius``          (n,) float32         bead radii, m
``kind``            (n,) uint8           :data:`KIND_CODES`: 0 bed (EPS), 1 rigid
                                         rod, 2 flexible rod, 3 jet bead
``n_bed``           () int64             number of bed grains
``markers_tip``,    (F, 2) float32       rods: tip (first bead), centre (mean of
``markers_centre``,                      the beads) and tail (last bead); jets:
``markers_tail``                         ``markers_centre`` only (centre of mass)
``cell``            (3,) float64         (x_left, x_right, y_floor) of the cell, m
``surface_y``       () float64           the bed's initial free surface, m
``capture_hz``      () float64           frames per simulated second
``complete``        () bool              False when the run stopped on an error
                                         or an interrupt (frames until then kept)
``stopped_by``      () str               '' or the exception's class name
``name``, ``seed``  () str, () int64     scene name and bed seed
``scene``           () str               the scene as JSON (Scene.from_json)
``format``          () int64             FORMAT_VERSION
==================  ==================  =========================================

:class:`StatesWriter` streams frames in chunks of :data:`CHUNK_FRAMES` to a raw
``states.npz.pos.part`` file and on ``close()`` encodes it
(:func:`encode_positions`) into ``states.npz`` (written to ``.part`` and
renamed: never a half-written file under the name).
"""

from __future__ import annotations

import os
import struct
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "FORMAT_VERSION",
    "KIND_BED",
    "KIND_RIGID",
    "KIND_FLEXIBLE",
    "KIND_JET",
    "KIND_CODES",
    "STATES_NAME",
    "CHUNK_FRAMES",
    "encode_positions",
    "decode_positions",
    "Record",
    "StatesWriter",
    "StatesBuffer",
    "States",
    "load_states",
    "states_path",
    "intruder_markers",
]

FORMAT_VERSION = 2
#: the unit of pos_delta_um and intruder_delta_um, m
POSITION_UNIT_M = 1e-6
STATES_NAME = "states.npz"
KIND_BED = 0
KIND_RIGID = 1
KIND_FLEXIBLE = 2
KIND_JET = 3
KIND_CODES = {"bed": KIND_BED, "rigid": KIND_RIGID, "flexible": KIND_FLEXIBLE, "jet": KIND_JET}
#: frames buffered in memory before they are appended to the raw file
CHUNK_FRAMES = 32
#: dtype of ``pos`` (and the markers) in the file
POS_DTYPE = np.float32


@dataclass
class Record:
    """A run's recorded frames, as rendering reads them.

    ``t`` (F,) s; ``pos`` (F, n, 2) m, y up; ``radius`` (n,) m; ``kind`` (n,)
    uint8 (:data:`KIND_CODES`); ``markers`` name -> (F, 2) m ('tip', 'centre',
    'tail'); ``cell`` (x_left, x_right, y_floor) m or None; ``surface_y`` m or None.
    """

    t: np.ndarray
    pos: np.ndarray
    radius: np.ndarray
    kind: np.ndarray
    markers: dict[str, np.ndarray] = field(default_factory=dict)
    cell: tuple[float, float, float] | None = None
    surface_y: float | None = None

    @property
    def n_frames(self) -> int:
        return int(self.t.shape[0])

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    def frame_index(self, t_s: float) -> int:
        """Index of the recorded frame nearest to time ``t_s``."""
        return int(np.argmin(np.abs(self.t - float(t_s))))

    def markers_at(self, i: int) -> dict[str, np.ndarray]:
        return {k: np.asarray(v[i], dtype=np.float64) for k, v in self.markers.items()}


def intruder_markers(kind: str, ipos: np.ndarray) -> dict[str, np.ndarray]:
    """Tracked points from the intruder's bead positions (F, k, 2), m.

    Rods: tip (bead 0), centre (mean of the beads = centre of mass of equal
    beads, as in track.csv) and tail (last bead); jets: the centre only.
    """
    ipos = np.asarray(ipos, dtype=np.float64)
    centre = ipos.mean(axis=1).astype(POS_DTYPE)
    if kind == "jet":
        return {"centre": centre}
    return {"tip": ipos[:, 0].astype(POS_DTYPE), "centre": centre, "tail": ipos[:, -1].astype(POS_DTYPE)}


def encode_positions(pos, chunk: int = 256) -> np.ndarray:
    """(F, n, 2) positions, m -> int32 micrometres, frame 0 absolute, then frame-to-frame
    changes (see the module doc); rounding error at most 0.5 um. Reads pos in chunks
    of frames (it may be a memmap)."""
    F = len(pos)
    out = np.empty(np.shape(pos), np.int32)
    prev = None
    for a in range(0, F, chunk):
        q = np.rint(np.asarray(pos[a : a + chunk], np.float64) / POSITION_UNIT_M).astype(np.int64)
        out[a : a + chunk] = np.diff(q, axis=0, prepend=q[:1] * 0 if prev is None else prev[None])
        prev = q[-1]
    return out


def decode_positions(delta_um) -> np.ndarray:
    """The inverse of :func:`encode_positions`: (F, n, 2) float32 positions, m."""
    q = np.cumsum(np.asarray(delta_um), axis=0, dtype=np.int64)
    return (q * POSITION_UNIT_M).astype(POS_DTYPE)


class StatesWriter:
    """Streams captured frames to ``path`` (a states.npz; see the module doc).

    ``radius`` / ``kind`` cover the bed grains first, then the intruder's
    beads; ``append(t, bed_pos, intruder_pos)`` adds one frame.
    """

    def __init__(
        self,
        path,
        *,
        radius,
        kind,
        n_bed: int,
        intruder_kind: str,
        cell,
        surface_y: float,
        capture_hz: float,
        name: str = "",
        seed: int = -1,
        scene_json: str = "",
    ):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.raw_path = self.path.with_name(self.path.name + ".pos.part")
        self.radius = np.asarray(radius, np.float32)
        self.kind = np.asarray(kind, np.uint8)
        self.n = len(self.radius)
        self.n_bed = int(n_bed)
        self.intruder_kind = intruder_kind
        self.meta = dict(
            cell=np.asarray(cell, np.float64),
            surface_y=np.float64(surface_y),
            capture_hz=np.float64(capture_hz),
            name=np.str_(name),
            seed=np.int64(seed),
            scene=np.str_(scene_json),
            n_bed=np.int64(n_bed),
            format=np.int64(FORMAT_VERSION),
        )
        self._raw = open(self.raw_path, "wb")
        self._chunk = np.empty((CHUNK_FRAMES, self.n, 2), POS_DTYPE)
        self._fill = 0
        self._t: list[float] = []
        self._it: list[float] = []
        self._ipos: list[np.ndarray] = []
        self.closed = False

    @property
    def n_frames(self) -> int:
        return len(self._t)

    def append(self, t: float, bed_pos, intruder_pos) -> None:
        row = self._chunk[self._fill]
        row[: self.n_bed] = bed_pos
        row[self.n_bed :] = intruder_pos
        self._t.append(float(t))
        self._fill += 1
        if self._fill == CHUNK_FRAMES:
            self._flush()

    def append_intruder(self, t: float, intruder_pos) -> None:
        """Add one sample of the intruder alone (every sample of the run: intruder_t / _delta_um)."""
        self._it.append(float(t))
        self._ipos.append(np.asarray(intruder_pos, np.float32).copy())

    def _flush(self) -> None:
        if self._fill:
            self._raw.write(self._chunk[: self._fill].tobytes())
            self._fill = 0

    def close(self, complete: bool = True, stopped_by: str = "") -> Path | None:
        """Write states.npz from what was captured; returns its path (None if no frame)."""
        if self.closed:
            return self.path if self.path.exists() else None
        self.closed = True
        self._flush()
        self._raw.close()
        try:
            F = len(self._t)
            if F == 0:
                return None
            pos = np.memmap(self.raw_path, dtype=POS_DTYPE, mode="r", shape=(F, self.n, 2))
            markers = intruder_markers(self.intruder_kind, pos[:, self.n_bed :])
            k = self.n - self.n_bed
            ipos = np.stack(self._ipos) if self._ipos else np.zeros((0, k, 2), np.float32)
            arrays = dict(
                t=np.asarray(self._t, np.float64),
                pos_delta_um=encode_positions(pos),
                radius=self.radius,
                kind=self.kind,
                **{f"markers_{k}": v for k, v in markers.items()},
                **self.meta,
                intruder_t=np.asarray(self._it, np.float64),
                intruder_delta_um=encode_positions(ipos),
                complete=np.bool_(complete),
                stopped_by=np.str_(stopped_by),
            )
            tmp = self.path.with_name(self.path.name + ".part")
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **arrays)
            del pos
            os.replace(tmp, self.path)
            return self.path
        finally:
            try:
                os.remove(self.raw_path)
            except OSError:
                pass


class StatesBuffer:
    """The in-memory twin of :class:`StatesWriter` (small runs and tests):
    the same arguments without a path; :meth:`record` gives what the file would load as."""

    def __init__(self, *, radius, kind, n_bed: int, intruder_kind: str, cell, surface_y: float, **_meta):
        self.radius = np.asarray(radius, np.float32)
        self.kind = np.asarray(kind, np.uint8)
        self.n_bed = int(n_bed)
        self.intruder_kind = intruder_kind
        self.cell = tuple(float(c) for c in cell)
        self.surface_y = float(surface_y)
        self._t: list[float] = []
        self._pos: list[np.ndarray] = []

    def append_intruder(self, t: float, intruder_pos) -> None:
        """The file's full-rate intruder; not kept in memory (the track has it)."""

    @property
    def n_frames(self) -> int:
        return len(self._t)

    def append(self, t: float, bed_pos, intruder_pos) -> None:
        self._t.append(float(t))
        self._pos.append(np.concatenate([bed_pos, intruder_pos]).astype(POS_DTYPE))

    def record(self) -> Record:
        if not self._t:
            raise RuntimeError("no frame was captured yet")
        pos = np.stack(self._pos)
        markers = intruder_markers(self.intruder_kind, pos[:, self.n_bed :])  # as the writer: before rounding
        pos = decode_positions(encode_positions(pos))  # the file's micrometres
        return Record(
            t=np.asarray(self._t),
            pos=pos,
            radius=self.radius,
            kind=self.kind,
            markers=markers,
            cell=self.cell,
            surface_y=self.surface_y,
        )


# --------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------


@dataclass
class States:
    """A loaded states file: the :class:`Record` plus what the file says about its run."""

    record: Record
    path: Path
    n_bed: int
    capture_hz: float
    complete: bool
    stopped_by: str
    name: str
    seed: int
    scene_json: str

    @property
    def scene(self):
        from ..model.scene import Scene

        return Scene.from_json(self.scene_json) if self.scene_json else None

    @property
    def intruder_pos(self) -> np.ndarray:
        """(F, k, 2) intruder beads (a view; not read until used)."""
        return self.record.pos[:, self.n_bed :]


def states_path(run) -> Path:
    """The states file of a run folder (or the file itself)."""
    p = Path(run)
    if p.is_dir():
        p = p / STATES_NAME
    if not p.is_file():
        raise FileNotFoundError(f"no states file at {p} (was the run made with --video, --montage or --snapshots?)")
    return p


def _member_mmap(path: Path, zf: zipfile.ZipFile, name: str):
    """Memory-map a stored (uncompressed) .npy member of an .npz, or None."""
    info = zf.getinfo(name)
    if info.compress_type != zipfile.ZIP_STORED:
        return None
    with open(path, "rb") as f:
        f.seek(info.header_offset)
        head = f.read(30)
        if len(head) < 30 or head[:4] != b"PK\x03\x04":
            return None
        name_len, extra_len = struct.unpack("<HH", head[26:30])
        start = info.header_offset + 30 + name_len + extra_len
        f.seek(start)
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            return None
        offset = f.tell()
    if dtype.hasobject or int(np.prod(shape)) == 0:
        return None
    return np.memmap(path, dtype=dtype, mode="r", shape=shape, order="F" if fortran else "C", offset=offset)


def load_states(run, *, mmap: bool = True) -> States:
    """Read a run's states file (a run folder or the file).

    Format 2: ``pos`` is decoded into memory. Format 1 with ``mmap`` (default):
    ``pos`` is memory-mapped from the file.
    """
    path = states_path(run)
    with np.load(path, allow_pickle=False) as z:
        files = set(z.files)
        missing = [k for k in ("t", "radius", "kind") if k not in files]
        if "pos" not in files and "pos_delta_um" not in files:
            missing.append("pos")
        if missing:
            raise ValueError(f"{path} is not a states file: it lacks {', '.join(missing)}")
        data = {k: z[k] for k in files if k not in ("pos", "pos_delta_um")}
        pos = decode_positions(z["pos_delta_um"]) if "pos_delta_um" in files else None  # format 2
    if mmap and pos is None:
        with zipfile.ZipFile(path) as zf:
            pos = _member_mmap(path, zf, "pos.npy")
    if pos is None:
        with np.load(path, allow_pickle=False) as z:
            pos = z["pos"]
    markers = {k[len("markers_") :]: v for k, v in data.items() if k.startswith("markers_")}
    rec = Record(
        t=np.asarray(data["t"], np.float64),
        pos=pos,
        radius=np.asarray(data["radius"], np.float32),
        kind=np.asarray(data["kind"], np.uint8),
        markers=markers,
        cell=tuple(float(c) for c in data["cell"]) if "cell" in data else None,
        surface_y=float(data["surface_y"]) if "surface_y" in data else None,
    )
    if rec.pos.shape != (rec.n_frames, rec.n, 2):
        raise ValueError(f"{path}: pos has shape {rec.pos.shape}, expected ({rec.n_frames}, {rec.n}, 2)")

    def scalar(key, default, cast):
        return cast(data[key][()]) if key in data else default

    n_bed = scalar("n_bed", int(np.sum(rec.kind == KIND_BED)), int)
    return States(
        record=rec,
        path=path,
        n_bed=n_bed,
        capture_hz=scalar("capture_hz", float("nan"), float),
        complete=scalar("complete", True, bool),
        stopped_by=scalar("stopped_by", "", str),
        name=scalar("name", path.parent.name, str),
        seed=scalar("seed", -1, int),
        scene_json=scalar("scene", "", str),
    )
