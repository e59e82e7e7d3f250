"""Property-based validation of the whole input surface: Scene, scene JSON, bed npz, CLI.

Random bad values and malformed files must give a SceneError that names what is
wrong (exit code 2 and one line at the CLI), never a traceback and never a
silent run; random good scenes must survive a JSON round trip unchanged.

Holes these tests found, each now closed and pinned by a test at the end:
numeric strings passing the range checks ("0.1" for a float field), integers
too large for a float (OverflowError), scene files that are not UTF-8, and a
material's ``name`` overridden from JSON.
"""

import contextlib
import io
import json
import math
import zipfile
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pymgran.bed.bed import load_bed
from pymgran.model.errors import SceneError
from pymgran.model.scene import Scene

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

INF = math.inf
# (section, field, kind, lo, hi, lo_open, hi_open, nullable); kind: f float, i int, b bool
FIELDS = [
    ("cell", "width_m", "f", 0.02, 5.0, False, False, False),
    ("cell", "height_m", "f", 0.02, 5.0, False, False, False),
    ("cell", "wall_youngs_pa", "f", 0.0, 1e13, True, False, False),
    ("cell", "wall_poisson", "f", -1.0, 0.5, True, True, False),
    ("cell", "wall_friction", "f", 0.0, 10.0, False, False, False),
    ("cell", "wall_elasticity", "f", 0.0, 1.0, False, False, False),
    ("bed", "depth_m", "f", 0.01, 5.0, False, False, False),
    ("bed", "seed", "i", 0, 2**32 - 1, False, False, False),
    ("bed", "dispersity", "f", 0.0, 0.2, False, False, False),
    ("bed", "deposition_friction", "f", 0.0, 5.0, False, False, False),
    ("bed", "target_phi", "f", 0.0, 0.9069, True, False, True),
    ("intruder", "n", "i", 1, 1000, False, False, False),
    ("intruder", "rigid_bead_mass_kg", "f", 0.0, 1.0, True, False, False),
    ("intruder", "tilt_deg", "f", -90.0, 90.0, False, False, False),
    ("intruder", "offset_m", "f", -5.0, 5.0, False, False, False),
    ("intruder", "joint_damping_ratio", "f", 0.0, 10.0, False, False, False),
    ("drop", "h0_m", "f", 0.0, 10.0, False, False, False),
    ("drop", "gravity_m_s2", "f", 0.0, 100.0, True, False, False),
    ("run", "t_max_s", "f", 0.0, 1000.0, True, False, False),
    ("run", "sample_hz", "f", 0.0, 1e6, True, False, False),
    ("run", "stop_at_rest", "b", None, None, None, None, False),
    ("run", "rest_window_s", "f", 0.0, 100.0, True, False, False),
    ("run", "rest_displacement_m", "f", 0.0, 1.0, True, False, False),
    ("pymunk", "dt_s", "f", 0.0, 0.01, True, False, True),
    ("pymunk", "step_travel", "f", 0.0, 1.0, True, False, False),
    ("pymunk", "iterations", "i", 1, 10000, False, False, False),
    ("pymunk", "collision_slop_m", "f", 0.0, 1e-3, False, False, False),
    ("pymunk", "collision_bias", "f", 0.0, 1.0, True, True, False),
    ("reference", "dt_s", "f", 0.0, 0.01, True, False, True),
    ("reference", "steps_per_contact", "i", 5, 10000, False, False, False),
    ("reference", "alpha_kg_s", "f", 0.0, 100.0, False, False, True),
    ("reference", "restitution_speed_m_s", "f", 0.0, 100.0, True, False, False),
    ("reference", "friction", "b", None, None, None, None, False),
    ("reference", "skin_m", "f", 0.0, 0.01, True, False, False),
    ("skip", "freeze_bed", "b", None, None, None, None, False),
    ("skip", "rest_speed_m_s", "f", 0.0, 10.0, False, False, False),
    ("skip", "margin", "f", 0.0, 1.0, False, True, True),
    ("skip", "wake_allowance", "f", 0.0, 100.0, False, False, False),
    ("skip", "freeze_after_s", "f", 0.0, 100.0, False, False, False),
    ("skip", "mover_speed_m_s", "f", 0.0, 10.0, False, False, False),
    ("skip", "skin_m", "f", 0.0, 1.0, False, False, False),
    ("skip", "check_interval_s", "f", 0.0, 1.0, True, False, False),
]
MATERIAL_FIELDS = [
    ("diameter_m", 0.0, 1.0, True, False),
    ("mass_kg", 0.0, 10.0, True, False),
    ("youngs_pa", 0.0, 1e13, True, False),
    ("poisson", -1.0, 0.5, True, True),
    ("elasticity", 0.0, 1.0, False, False),
    ("friction", 0.0, 10.0, False, False),
    ("wall_damping_kg_s", 0.0, 1e3, False, False),
    ("remanence_t", 0.0, 2.0, False, False),
]
for _m in ("eps", "steel", "magnet"):
    for _f, _lo, _hi, _lop, _hop in MATERIAL_FIELDS:
        FIELDS.append((f"materials.{_m}", _f, "f", _lo, _hi, _lop, _hop, False))


def _parses_as_float(s: str) -> bool:
    try:
        float(s)
    except (ValueError, OverflowError):
        return False
    return True


# values of the wrong type (numeric strings: pinned by a test at the end)
NOT_A_NUMBER = st.one_of(
    st.text(max_size=8).filter(lambda s: not _parses_as_float(s)),
    st.lists(st.integers(0, 3), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
    st.booleans(),
)


def bad_floats(lo, hi, lo_open, hi_open, nullable):
    below = st.floats(max_value=lo, exclude_max=not lo_open, allow_nan=False, allow_infinity=False)
    above = st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False, allow_infinity=False)
    parts = [st.just(math.nan), st.just(INF), st.just(-INF), below, above, NOT_A_NUMBER]
    if not nullable:
        parts.append(st.none())
    return st.one_of(parts)


def bad_ints(lo, hi):
    return st.one_of(
        st.integers(max_value=lo - 1, min_value=-(2**62)),
        st.integers(min_value=hi + 1, max_value=2**62),
        st.floats(allow_nan=True).filter(lambda x: not (math.isfinite(x) and x.is_integer())),
        NOT_A_NUMBER,
        st.none(),
    )


BAD_BOOLS = st.one_of(st.integers(), st.text(max_size=5), st.none(), st.floats(), st.lists(st.booleans(), max_size=1))


def bad_value(spec):
    _, _, kind, lo, hi, lo_open, hi_open, nullable = spec
    if kind == "f":
        return bad_floats(lo, hi, lo_open, hi_open, nullable)
    if kind == "i":
        return bad_ints(lo, hi)
    return BAD_BOOLS


def scene_dict_with(section: str, field: str, value) -> dict:
    d: dict = {}
    node = d
    for part in section.split("."):
        node = node.setdefault(part, {})
    node[field] = value
    return d


@st.composite
def field_and_bad_value(draw):
    spec = draw(st.sampled_from(FIELDS))
    return spec[0], spec[1], draw(bad_value(spec))


@SETTINGS
@given(field_and_bad_value())
def test_bad_field_values_name_the_field(case):
    section, field, value = case
    with pytest.raises(SceneError) as ei:
        Scene.from_dict(scene_dict_with(section, field, value))
    assert f"{section}.{field}" in str(ei.value)
    assert "\n" not in str(ei.value)


@SETTINGS
@given(
    section=st.sampled_from(["cell", "bed", "intruder", "drop", "run", "pymunk", "reference", "skip"]),
    key=st.text(min_size=1, max_size=10),
    value=st.integers(),
)
def test_unknown_fields_are_refused(section, key, value):
    from dataclasses import fields as dc_fields

    known = {f.name for f in dc_fields(type(getattr(Scene(), section)))}
    assume(key not in known)
    with pytest.raises(SceneError, match="unknown field"):
        Scene.from_dict({section: {key: value}})


@SETTINGS
@given(st.one_of(st.text(max_size=12), st.integers(), st.none(), st.lists(st.text(max_size=3), max_size=2)))
def test_bad_names_of_things(value):
    assume(value not in ("pymunk", "reference", "rigid", "flexible", "jet", "eps", "steel", "magnet", None))
    for d, name in (
        ({"engine": value}, "engine"),
        ({"intruder": {"kind": value}}, "intruder.kind"),
        ({"intruder": {"material": value}}, "intruder.material"),
    ):
        with pytest.raises(SceneError, match=name.replace(".", r"\.")):
            Scene.from_dict(d)


@SETTINGS
@given(kind=st.sampled_from(["rigid", "flexible"]), rows=st.integers(1, 5))
def test_rows_and_columns_are_for_jets_only(kind, rows):
    with pytest.raises(SceneError, match=r"intruder\.rows and intruder\.columns are for jets only"):
        Scene.from_dict({"intruder": {"kind": kind, "rows": rows}})


@SETTINGS
@given(which=st.sampled_from([("rows", 1, 1000), ("columns", 1, 100)]), data=st.data())
def test_bad_jet_shape(which, data):
    name, lo, hi = which
    value = data.draw(bad_ints(lo, hi).filter(lambda v: v is not None))
    with pytest.raises(SceneError, match=rf"intruder\.{name}"):
        Scene.from_dict({"intruder": {"kind": "jet", name: value}})


# -- scene JSON ------------------------------------------------------------------------------
JSON_VALUES = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.floats(allow_nan=False, allow_infinity=False),
        st.integers(-(10**6), 10**6),
        st.text(max_size=6).filter(lambda s: not _parses_as_float(s)),
    ),
    lambda children: st.one_of(
        st.lists(children, max_size=3), st.dictionaries(st.text(max_size=6), children, max_size=3)
    ),
    max_leaves=8,
)


@SETTINGS
@given(st.one_of(st.text(max_size=60), JSON_VALUES.map(json.dumps)))
def test_malformed_scene_json_is_a_scene_error(text):
    try:
        scene = Scene.from_json(text)
    except SceneError as exc:
        assert "\n" not in str(exc)
    else:  # only a JSON object of known keys can be a scene, and then it round-trips
        assert Scene.from_json(scene.to_json()) == scene


def _paths(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


DEFAULT_PATHS = list(_paths(Scene().to_dict()))


@SETTINGS
@given(path=st.sampled_from(DEFAULT_PATHS), value=JSON_VALUES)
def test_wrong_typed_json_never_crashes(path, value):
    d = Scene().to_dict()
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    try:
        scene = Scene.from_json(json.dumps(d))
    except SceneError:
        return
    again = Scene.from_json(scene.to_json())  # a value that was accepted is a real scene
    assert again == scene
    # and a scene that was accepted can be laid out without a traceback
    scene.intruder_height_m(), scene.intruder_width_m(), scene.name, scene.hash()


@SETTINGS
@given(
    st.one_of(
        st.text(max_size=100).map(str.encode),
        st.binary(max_size=200).map(lambda b: b.decode("utf-8", "replace").encode()),
    )
)
def test_garbage_scene_file_is_a_scene_error(tmp_path_factory, raw):
    assert _is_utf8(raw)  # non-UTF-8 files: pinned by a test at the end
    p = tmp_path_factory.mktemp("scene") / "scene.json"
    p.write_bytes(raw)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except ValueError:
        data = _NOT_JSON
    try:
        scene = Scene.load(p)
    except SceneError as exc:
        msg = str(exc)
        assert "\n" not in msg
        if data is _NOT_JSON:
            assert "not valid JSON" in msg, msg
        elif not isinstance(data, dict):
            assert "must be a JSON object" in msg, msg
        return
    # loaded: then the file was a scene's JSON object, and it is that scene
    assert data is not _NOT_JSON and isinstance(data, dict), raw
    assert Scene.from_dict(data) == scene


_NOT_JSON = object()


def _is_utf8(raw: bytes) -> bool:
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


# -- good scenes round-trip -------------------------------------------------------------------
@st.composite
def good_scenes(draw):
    kind = draw(st.sampled_from(["rigid", "flexible", "jet"]))
    fl = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False))  # noqa: E731
    intr = {
        "kind": kind,
        "tilt_deg": fl(-30, 30),
        "joint_damping_ratio": fl(0, 2),
        "rigid_bead_mass_kg": fl(1e-4, 1e-3),
    }
    if kind == "jet":
        intr.update(rows=draw(st.integers(1, 20)), columns=draw(st.integers(1, 4)))
        intr.pop("tilt_deg")
    else:
        intr["n"] = draw(st.integers(1, 20))
    d = {
        "engine": draw(st.sampled_from(["pymunk", "reference"])),
        "cell": {"width_m": fl(0.3, 1.0), "wall_friction": fl(0, 1), "wall_elasticity": fl(0, 1)},
        "bed": {
            "depth_m": fl(0.01, 0.3),
            "seed": draw(st.integers(0, 2**32 - 1)),
            "dispersity": fl(0, 0.2),
            "target_phi": draw(st.none() | st.floats(0.8, 0.85)),
        },
        "intruder": intr,
        "drop": {"h0_m": fl(0, 0.5), "gravity_m_s2": fl(1, 20)},
        "run": {"t_max_s": fl(0.01, 10), "sample_hz": fl(10, 1e4), "stop_at_rest": draw(st.booleans())},
        "pymunk": {"dt_s": fl(1e-6, 1e-3), "iterations": draw(st.integers(1, 200))},
        "reference": {"dt_s": draw(st.none() | st.floats(1e-8, 1e-5)), "friction": draw(st.booleans())},
        "skip": {"freeze_bed": draw(st.booleans())},
        "materials": {"eps": {"elasticity": fl(0, 1)}, "steel": {"friction": fl(0, 1)}},
    }
    return d


@SETTINGS
@given(good_scenes())
def test_good_scenes_round_trip_through_json(d):
    scene = Scene.from_dict(d)
    text = scene.to_json()
    again = Scene.from_json(text)
    assert again == scene
    assert again.hash() == scene.hash()
    assert again.to_json() == text


# -- bed npz -----------------------------------------------------------------------------------
@SETTINGS
@given(st.binary(max_size=400))
def test_garbage_bed_file_is_a_scene_error(tmp_path_factory, raw):
    p = tmp_path_factory.mktemp("bed") / "bed.npz"
    p.write_bytes(raw)
    with pytest.raises(SceneError, match="bed file"):
        load_bed(p)


def _valid_bed_arrays(n=12):
    rng = np.random.default_rng(0)
    r = np.full(n, 2.35e-3)
    x = 0.01 + 0.006 * np.arange(n)
    return dict(
        pos=np.column_stack([x, np.full(n, 0.005)]),
        radius=r,
        mass=np.full(n, 1.69e-6),
        surface_y=0.0074,
        phi=0.8,
        walls=np.array([0.0, 0.1, 0.0]),
        seed=3 + 0 * rng.integers(1),
    )


ARRAY_VALUES = st.one_of(
    st.just(np.array([])),
    st.just(np.array(["a", "b"])),
    st.just(np.array(np.nan)),
    st.just(np.array([np.inf])),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6).map(np.array),
    st.lists(st.lists(st.floats(-1, 1), min_size=3, max_size=3), min_size=1, max_size=4).map(np.array),
    st.integers(-5, 5).map(np.array),
    st.just(np.zeros((2, 2, 2))),
)


@SETTINGS
@given(
    key=st.sampled_from(["pos", "radius", "mass", "surface_y", "phi", "walls", None]),
    value=ARRAY_VALUES,
    drop=st.sampled_from([None, "pos", "radius", "mass", "surface_y", "phi", "walls"]),
)
def test_malformed_bed_arrays(tmp_path_factory, key, value, drop):
    data = _valid_bed_arrays()
    if key is not None:
        data[key] = value
    if drop is not None:
        data.pop(drop)
    p = tmp_path_factory.mktemp("bed") / "bed.npz"
    np.savez(p, **data)
    try:
        bed = load_bed(p)
    except SceneError as exc:
        assert "bed file" in str(exc) and "\n" not in str(exc)
        return
    # accepted: then it is a real bed
    n = len(bed)
    assert n >= 1 and bed.pos.shape == (n, 2) and np.all(np.isfinite(bed.pos))
    assert np.all(bed.radius > 0) and np.all(bed.mass > 0) and math.isfinite(bed.surface_y)


@SETTINGS
@given(cut=st.integers(0, 2000), flip=st.integers(0, 2000))
def test_damaged_bed_file(tmp_path_factory, cut, flip):
    d = tmp_path_factory.mktemp("bed")
    good = d / "good.npz"
    np.savez_compressed(good, **_valid_bed_arrays())
    raw = bytearray(good.read_bytes())
    raw = raw[: max(1, len(raw) - cut)] if cut else raw
    if flip < len(raw):
        raw[flip] ^= 0xFF
    damaged = raw != good.read_bytes()
    p = d / "bad.npz"
    p.write_bytes(bytes(raw))
    try:
        bed = load_bed(p)
    except SceneError as exc:
        assert damaged and "bed file" in str(exc) and "\n" not in str(exc), str(exc)
        return
    # loaded: then no byte that holds data was hit (the zip's checksums guard them), only
    # metadata such as a time stamp: it is the good bed, exactly
    want = _valid_bed_arrays()
    assert np.array_equal(bed.pos, want["pos"]) and np.array_equal(bed.radius, want["radius"])
    assert np.array_equal(bed.mass, want["mass"]) and bed.walls == tuple(want["walls"])
    assert (bed.surface_y, bed.phi, bed.seed) == (want["surface_y"], want["phi"], want["seed"])


def test_bed_file_that_is_a_plain_npy_or_a_zip_of_junk(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros(3))
    (tmp_path / "a.npy").rename(tmp_path / "a.npz")
    with zipfile.ZipFile(tmp_path / "b.npz", "w") as z:
        z.writestr("pos.npy", b"not an array")
    for name in ("a.npz", "b.npz", "missing.npz"):
        with pytest.raises(SceneError, match="bed file"):
            load_bed(tmp_path / name)


# -- the command line ---------------------------------------------------------------------------
def _bad_number_text(lo, hi, lo_open, hi_open):
    return st.one_of(
        st.sampled_from(["nan", "inf", "-inf", "abc", "1,5", "", "0x10"]),
        st.floats(max_value=lo, exclude_max=not lo_open, allow_nan=False, allow_infinity=False).map(repr),
        st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False, allow_infinity=False).map(repr),
    )


def _bad_int_text(lo, hi):
    return st.one_of(
        st.sampled_from(["1.5", "abc", "", "nan", "1e3"]),
        st.integers(max_value=lo - 1, min_value=-(10**30)).map(str),
        st.integers(min_value=hi + 1, max_value=10**30).map(str),
    )


CLI_BAD = st.one_of(
    st.tuples(st.just("--h0"), _bad_number_text(0.0, 10.0, False, False)),
    st.tuples(st.just("--tilt"), _bad_number_text(-90.0, 90.0, False, False)),
    st.tuples(st.just("--offset"), _bad_number_text(-5.0, 5.0, False, False)),
    st.tuples(st.just("--bed-width"), _bad_number_text(0.02, 5.0, False, False)),
    st.tuples(st.just("--bed-depth"), _bad_number_text(0.01, 5.0, False, False)),
    st.tuples(st.just("--phi"), _bad_number_text(0.0, 0.9069, True, False)),
    st.tuples(st.just("--dt"), _bad_number_text(0.0, 0.01, True, False)),
    st.tuples(st.just("--t-max"), _bad_number_text(0.0, 1000.0, True, False)),
    st.tuples(st.just("--sample-hz"), _bad_number_text(0.0, 1e6, True, False)),
    st.tuples(st.just("--n"), _bad_int_text(1, 1000)),
    st.tuples(st.just("--seed"), _bad_int_text(0, 2**32 - 1)),
    st.tuples(st.just("--iterations"), _bad_int_text(1, 10000)),
    st.tuples(st.just("--intruder"), st.text(max_size=6).filter(lambda s: s not in ("rigid", "flexible", "jet"))),
)


@SETTINGS
@given(CLI_BAD)
def test_cli_bad_numbers_exit_2_with_one_line(opt):
    from pymgran.cli import main

    argv = ["run", f"{opt[0]}={opt[1]}", "--no-video", "--out", "/nonexistent/never-written"]
    err, out = io.StringIO(), io.StringIO()
    ran = mock.Mock(side_effect=AssertionError("a run started on bad input"))
    with (
        mock.patch("pymgran.run.simulate.simulate", ran),
        mock.patch("pymgran.engines.pour.get_bed", ran),
        contextlib.redirect_stderr(err),
        contextlib.redirect_stdout(out),
    ):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's own errors
            rc = exc.code
    assert rc == 2, (argv, err.getvalue())
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pymgran: "), err.getvalue()
    assert "Traceback" not in err.getvalue()
    ran.assert_not_called()


@SETTINGS
@given(st.binary(min_size=1, max_size=200))
def test_cli_garbage_bed_file_exits_2(tmp_path_factory, raw):
    from pymgran.cli import main

    p = tmp_path_factory.mktemp("cli") / "bed.npz"
    p.write_bytes(raw)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["run", "--bed", str(p), "--no-video", "--out", str(p.parent / "out")])
    assert rc == 2 and len(err.getvalue().strip().splitlines()) == 1


# -- holes found by these tests, now closed ------------------------------------
def test_numeric_string_is_refused():
    with pytest.raises(SceneError, match=r"drop\.gravity_m_s2"):
        Scene.from_dict({"drop": {"gravity_m_s2": "9.81"}})


def test_huge_integer_is_a_scene_error():
    with pytest.raises(SceneError, match=r"drop\.h0_m"):
        Scene.from_json('{"drop": {"h0_m": 1' + "0" * 400 + "}}")


def test_non_utf8_scene_file_is_a_scene_error(tmp_path):
    p = tmp_path / "scene.json"
    p.write_bytes(b"\xff\xfe\x00{}")
    with pytest.raises(SceneError):
        Scene.load(p)


def test_material_name_cannot_be_overridden():
    with pytest.raises(SceneError):
        Scene.from_dict({"materials": {"eps": {"name": "steel"}}})
