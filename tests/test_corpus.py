"""Corpus generation: layout, schema, reproducibility (workers, resume, regenerate), refusals, readers."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from spallsim.datasets import load, load_arrays, open_dataset
from spallsim.datasets.schema import corpus_schema, rows_to_table
from spallsim.gen import corpus
from spallsim.gen.parameters import (
    RECTANGULAR,
    BallDefect,
    InnerRaceDefect,
    Operating,
    OuterRaceDefect,
    sloped_profile,
)
from spallsim.gen.sensor import SensorParams
from spallsim.gen.simulation import Case
from spallsim.gen.spec import load_spec

SPEC = """
name = "tiny"
root_seed = 7
n_samples = 10
shard_size = 3
[window]
duration_s = 0.04
fs_hz = 24000
[bearings]
names = ["6205"]
[faults]
healthy = 0.3
outer_race = 0.7
[defect]
length_mm = {dist = "uniform", low = 0.5, high = 1.5}
depth_mm = 0.2
angle_deg = 0
[operating]
rpm = {dist = "uniform", low = 1200, high = 1800}
load_n = {dist = "uniform", low = 500, high = 1500}
[sensor]
snr_db = {dist = "uniform", low = 10, high = 20}
[splits]
method = "random"
train = 0.6
validation = 0.2
test = 0.2
"""

REQUIRED = ["sample_id", "split", "signal", "fs_hz", "rpm", "load_n", "fault", "defect_length_mm", "defect_depth_mm",
            "defect_angle_deg", "snr_db", "bearing", "n_balls", "ball_diameter_mm", "pitch_diameter_mm",
            "contact_angle_deg", "bpfo_hz", "bpfi_hz", "bsf_hz", "ftf_hz", "events", "load_angle_deg", "rpm_start",
            "rpm_end", "speed_profile", "defect_profile", "defect_ball", "defects", "rotating_load_n",
            "rotating_load_angle_deg"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("c") / "tiny"
    manifest = corpus.generate(load_spec(SPEC), out, workers=1, progress=False)
    return out, manifest


def test_layout_card_and_manifest(tiny):
    out, manifest = tiny
    files = sorted(p.name for p in (out / "data").glob("*.parquet"))
    assert all(f.split("-")[0] in ("train", "validation", "test") and f.endswith(".parquet") for f in files)
    n = {s: int(f.split("-of-")[1][:5]) for f in files for s in [f.split("-")[0]]}
    assert all(sum(f.startswith(s + "-") for f in files) == k for s, k in n.items())
    assert sum(s["rows"] for s in manifest["shards"]) == 10
    card = (out / "README.md").read_text()
    assert card.startswith("---\nconfigs:") and "path: data/train-*" in card and "root_seed = 7" in card
    assert json.loads((out / "manifest.json").read_text())["shards"][0]["sha256"] == manifest["shards"][0]["sha256"]


def test_schema_columns_types_and_provenance(tiny):
    out, _ = tiny
    schema = pq.read_schema(next((out / "data").glob("train-*.parquet")))
    assert set(REQUIRED) <= set(schema.names)
    assert str(schema.field("signal").type) == "fixed_size_list<element: float>[960]"
    assert str(schema.field("events").type) == (
        "list<element: struct<ball: int32, t_entry: double, t_liftoff: double, t_bottom: double, "
        "t_exit_impact: double, t_exit: double, defect: int32, race: string>>")
    assert str(schema.field("defects").type) == (
        "list<element: struct<kind: string, length_mm: double, depth_mm: double, angle_deg: double, ball: int32, "
        "profile: string, edge_fraction: double>>")
    meta = json.loads(schema.metadata[b"spallsim"])
    assert meta["root_seed"] == 7 and "n_samples = 10" in meta["spec_toml"]


def test_labels_follow_the_plan_and_events_lie_in_the_window(tiny):
    out, _ = tiny
    df = load(out)
    plan = load_spec(SPEC).plan().set_index("sample_id")
    df = df.set_index("sample_id").sort_index()
    assert list(df.index) == list(range(10))
    for col in ("split", "fault", "rpm", "load_n", "snr_db"):
        assert (df[col] == plan[col]).all(), col
    faulty = df[df.fault == "outer_race"]
    assert faulty.defect_length_mm.notna().all() and df[df.fault == "healthy"].events.map(len).eq(0).all()
    assert (df.speed_profile == "constant").all() and (df.rpm_start == df.rpm).all() and (df.rpm_end == df.rpm).all()
    assert (df.load_angle_deg == 0).all() and df.defect_ball.isna().all()
    assert (faulty.defect_profile == "rectangular").all() and df[df.fault == "healthy"].defect_profile.isna().all()
    assert df[df.fault == "healthy"].defects.map(len).eq(0).all()
    for d, length in zip(faulty.defects, faulty.defect_length_mm, strict=True):
        assert [x["kind"] for x in d] == ["outer_race"] and d[0]["length_mm"] == length and d[0]["ball"] == -1
    for events, rpm in zip(faulty.events, faulty.rpm, strict=True):
        entries = [e["t_entry"] for e in events if e["t_entry"] is not None]
        # ball passes come at BPFO (kinematic, minus 1-2 % slip)
        if len(entries) >= 2:
            bpfo = 3.5848 * rpm / 60
            assert 1 / np.diff(entries).mean() == pytest.approx(bpfo, rel=0.04)
        assert all(-0.01 < e["t_exit"] < 0.05 for e in events if e["t_exit"] is not None)


def test_signals_as_one_array_without_per_row_copies(tiny):
    out, _ = tiny
    df = load(out, split="train")
    assert np.shares_memory(df.signal.iloc[0], df.signal.iloc[-1]) or len(df) < 2 or \
        df.signal.iloc[0].base is df.signal.iloc[1].base
    X, labels = load_arrays(out, split="train", columns=["fault"])
    assert X.dtype == np.float32 and X.shape == (len(labels), 960)
    assert open_dataset(out).count_rows() == 10


def test_regenerate_rebuilds_a_row_exactly(tiny):
    out, _ = tiny
    df = load(out).set_index("sample_id")
    for i in (0, 7):
        row = corpus.regenerate(out, i)
        np.testing.assert_array_equal(row["signal"], df.loc[i, "signal"])
        assert row["fault"] == df.loc[i, "fault"]


@pytest.mark.slow
def test_two_workers_and_resume_give_the_same_corpus(tiny, tmp_path):
    _, manifest = tiny
    two = corpus.generate(load_spec(SPEC), tmp_path / "two", workers=2, progress=False)
    assert [s["sha256"] for s in two["shards"]] == [s["sha256"] for s in manifest["shards"]]
    # a killed run: one shard and the manifest missing, a temporary file left behind
    (tmp_path / "two" / two["shards"][1]["file"]).unlink()
    (tmp_path / "two" / "manifest.json").unlink()
    (tmp_path / "two" / "data" / ".train-00000-of-00002.parquet.dead.tmp").write_bytes(b"partial")
    again = corpus.generate(load_spec(SPEC), tmp_path / "two", workers=1, resume=True, progress=False)
    assert [s["sha256"] for s in again["shards"]] == [s["sha256"] for s in manifest["shards"]]
    assert not list((tmp_path / "two" / "data").glob(".*"))


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_corpus(tiny, tmp_path):
    pytest.importorskip("distributed")
    _, manifest = tiny
    dask = corpus.generate(load_spec(SPEC), tmp_path / "dask", workers=2, scheduler="dask", progress=False)
    assert [s["sha256"] for s in dask["shards"]] == [s["sha256"] for s in manifest["shards"]]


def test_non_empty_folder_and_foreign_spec_are_refused(tiny, tmp_path):
    out, _ = tiny
    with pytest.raises(ValueError, match="not empty"):
        corpus.generate(load_spec(SPEC), out, workers=1, progress=False)
    other = load_spec(SPEC.replace("root_seed = 7", "root_seed = 8"))
    with pytest.raises(ValueError, match="another spec"):
        corpus.generate(other, out, workers=1, resume=True, progress=False)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="no spallsim corpus"):
        corpus.generate(load_spec(SPEC), tmp_path / "x", workers=1, resume=True, progress=False)
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == ["notes.txt"]


def test_huggingface_datasets_reads_the_splits_and_features(tiny):
    datasets = pytest.importorskip("datasets")
    out, _ = tiny
    dd = datasets.load_dataset("parquet", data_dir=str(out / "data"))
    assert set(dd) == {"train", "validation", "test"}
    assert sum(len(d) for d in dd.values()) == 10
    feat = dd["train"].features["signal"]
    assert feat.length == 960 and feat.feature.dtype == "float32"
    assert dd["test"].features["fault"].dtype == "string"
    assert dd["train"].features["speed_profile"].dtype == "string"
    defects = dd["train"].features["defects"]
    fields = defects.feature if hasattr(defects, "feature") else defects[0]  # List / Sequence of a struct
    assert fields["kind"].dtype == "string" and fields["ball"].dtype == "int32"
    assert {"defect", "race"} <= set(dd["train"].features["events"][0] if isinstance(
        dd["train"].features["events"], list) else dd["train"].features["events"].feature)


def test_torch_windows_stream_every_window_once_across_workers(tiny):
    torch = pytest.importorskip("torch")
    from spallsim.datasets import TorchWindows

    out, _ = tiny
    X, labels = load_arrays(out, split="train", columns=["fault", "defect_length_mm"])
    ds = TorchWindows(out, "train", label="fault", batch_size=2)
    loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=2)
    got = [(x, y) for x, y in loader]
    assert sum(len(y) for _, y in got) == len(labels)
    assert math.isclose(float(sum(x.double().sum() for x, _ in got)), float(X.astype(np.float64).sum()), rel_tol=1e-9)
    assert ds.classes == sorted(labels.fault.unique())
    reg = TorchWindows(out, "train", label="defect_length_mm", batch_size=4)
    assert next(iter(reg))[1].dtype == torch.float32


def test_custom_bearing_geometry_in_a_spec(tmp_path):
    spec = load_spec(SPEC.replace('names = ["6205"]', 'names = ["mine"]\n[bearings.custom.mine]\nn_balls = 10\n'
                                  'ball_diameter_mm = 6.0\npitch_diameter_mm = 40.0').replace("n_samples = 10",
                                                                                         "n_samples = 2"))
    corpus.generate(spec, tmp_path / "c", workers=1, progress=False)
    df = load(tmp_path / "c")
    assert (df.bearing == "mine").all() and (df.n_balls == 10).all() and (df.ball_diameter_mm == 6.0).all()
    with pytest.raises(ValueError, match="n_balls"):
        load_spec(SPEC.replace('names = ["6205"]', 'names = ["big"]\n[bearings.custom.big]\nn_balls = 40\n'
                               'ball_diameter_mm = 9.0\npitch_diameter_mm = 40.0'))


def test_engine_and_generation_import_neither_torch_nor_sklearn():
    import subprocess
    import sys

    code = ("import sys, spallsim.gen, spallsim.gen.corpus, spallsim.datasets, spallsim.cli; "
            "print(sorted(m for m in ('torch', 'sklearn') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# --- inner-race, ball and multiple defects, profiles, load angle, speed profiles ----------------------------------

MIXED = """
name = "mixed"
root_seed = 11
n_samples = 40
shard_size = 4
[window]
duration_s = 0.1
fs_hz = 24000
[faults]
healthy = 0.1
inner_race = 0.3
ball = 0.3
multiple = 0.3
[defect]
length_mm = {dist = "uniform", low = 0.8, high = 1.5}
depth_mm = 0.2
profile = {dist = "choice", values = ["rectangular", "sloped", "rounded"]}
edge_fraction = {dist = "uniform", low = 0.1, high = 0.3}
[operating]
rpm = {dist = "uniform", low = 1400, high = 1800}
load_n = 1500
load_angle_deg = {dist = "uniform", low = -20, high = 20}
rotating_load_n = {dist = "loguniform", low = 1, high = 100}
speed_profile = {dist = "choice", values = ["constant", "ramp", "sinusoid"]}
ramp_fraction = 0.1
fluctuation = 0.03
fluctuation_hz = 5.0
[sensor]
snr_db = 20
[splits]
method = "random"
train = 0.5
validation = 0.0
test = 0.5
"""


def test_cases_follow_the_plan():
    spec = load_spec(MIXED)
    plan = spec.plan()
    assert set(plan.fault) == {"healthy", "inner_race", "ball", "multiple"}
    assert set(plan.speed_profile) == {"constant", "ramp", "sinusoid"}
    types = {"outer_race": OuterRaceDefect, "inner_race": InnerRaceDefect, "ball": BallDefect}
    for _, row in plan.iterrows():
        case = corpus._case(row, corpus._generation_rng(row), spec.bearings)
        kinds = [row.defect_kind, row.defect2_kind][:len(case.defects)]
        assert [d.kind for d in case.defects] == ([] if row.fault == "healthy" else kinds)
        assert len(case.defects) == {"healthy": 0, "multiple": 2}.get(row.fault, 1)
        for d, prefix in zip(case.defects, ("defect_", "defect2_"), strict=False):
            assert type(d) is types[d.kind]
            assert (d.length_mm, d.depth_mm, d.angle_deg) == tuple(row[prefix + k] for k in ("length_mm", "depth_mm",
                                                                                           "angle_deg"))
            name = row[prefix + "profile"]
            assert corpus.profile_label(d.profile)[0] == name
            if name == "sloped":
                assert d.profile == sloped_profile(row[prefix + "edge_fraction"])
            elif name == "rectangular":
                assert d.profile == RECTANGULAR
            if d.kind == "ball":
                assert d.ball == row.defect_ball
        assert case.operating.rpm == row.rpm and case.operating.load_angle_deg == row.load_angle_deg
        assert (case.operating.rotating_load_n, case.operating.rotating_load_angle_deg) == (
            row.rotating_load_n, row.rotating_load_angle_deg)
        assert 1.0 <= row.rotating_load_n <= 100.0 and -180.0 <= row.rotating_load_angle_deg <= 180.0
        if row.speed_profile == "constant":
            assert case.speed_profile is None
        else:
            sp = case.speed_profile
            assert sp.rpm_at(0.0) == pytest.approx(row.rpm_start, rel=1e-12)
            assert sp.rpm_at(0.1) == pytest.approx(row.rpm_end, rel=1e-12)
            if row.speed_profile == "ramp":
                assert sp.mean_rpm(0.1) == pytest.approx(row.rpm, rel=1e-12)
                assert row.rpm_end / row.rpm_start == pytest.approx(1.1)


def _fake_result(case, events):
    return SimpleNamespace(case=case, fs_hz=24000.0, events=pd.DataFrame(events, columns=[
        "ball", "defect", "race", "t_entry", "t_liftoff", "t_bottom", "t_exit_impact", "t_exit"]))


def test_shard_row_labels_every_defect_and_the_speed():
    """Without the engine: the labels of a multiple-defect, ramped case, written through the shard schema."""
    spec = load_spec(MIXED)
    plan = spec.plan()
    row = plan[(plan.fault == "multiple") & (plan.speed_profile == "ramp")].iloc[0]
    case = corpus._case(row, corpus._generation_rng(row), spec.bearings)
    events = [(3, 0, "inner", 0.01, np.nan, np.nan, 0.0102, 0.0104), (5, 1, "outer", 0.02, 0.0201, np.nan, np.nan,
                                                                        np.nan)]
    params = SensorParams(snr_db=20.0)
    out = corpus.shard_row(_fake_result(case, events), np.zeros(2400), 0.1, params, ["snr_db"], sample_id=1,
                           split="test", seed_entropy="11", speed_profile="ramp")
    assert out["fault"] == "multiple" and out["speed_profile"] == "ramp" and out["load_angle_deg"] == row.load_angle_deg
    assert (out["rpm"], out["rpm_start"], out["rpm_end"]) == (row.rpm, row.rpm_start, row.rpm_end)
    mean = case.speed_profile.mean_rpm(0.1)
    assert out["shaft_hz"] == pytest.approx(mean / 60, rel=1e-15) and out["shaft_hz"] == pytest.approx(row.rpm / 60)
    assert [d["kind"] for d in out["defects"]] == [row.defect_kind, row.defect2_kind]
    assert out["defect_length_mm"] == row.defect_length_mm and out["defects"][1]["length_mm"] == row.defect2_length_mm
    assert out["defect_profile"] == row.defect_profile
    has_ball = "ball" in (row.defect_kind, row.defect2_kind)
    assert [d["ball"] for d in out["defects"]] == [int(row.defect_ball) if k == "ball" else -1
                                                   for k in (row.defect_kind, row.defect2_kind)]
    assert out["defect_ball"] == row.defect_ball if has_ball else math.isnan(out["defect_ball"])
    assert out["events"][1] == {"ball": 5, "defect": 1, "race": "outer", "t_entry": 0.02, "t_liftoff": 0.0201,
                                "t_bottom": None, "t_exit_impact": None, "t_exit": None}
    back = rows_to_table([out], corpus_schema(2400, [], False, {})).to_pylist()[0]
    assert same_records(back["defects"], out["defects"]) and same_records(back["events"], out["events"])
    # a healthy case at a constant speed, from a caller that names no speed profile (as timing_study does)
    hcase = Case(case.bearing, None, Operating(1500.0, 1000.0))
    h = corpus.shard_row(_fake_result(hcase, []), np.zeros(2400), 0.1, params, [], sample_id=0, split="train")
    assert h["fault"] == "healthy" and h["defects"] == [] and h["defect_profile"] is None
    assert h["speed_profile"] == "constant" and h["rpm_start"] == h["rpm_end"] == h["rpm"]
    assert math.isnan(h["defect_ball"]) and math.isnan(h["defect_length_mm"])


def same_records(a, b) -> bool:
    """Lists of dicts equal, NaN equal to NaN."""
    same = lambda x, y: x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
    return len(a) == len(b) and all(x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
                                    for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    out = tmp_path_factory.mktemp("m") / "mixed"
    spec = load_spec(MIXED.replace("n_samples = 40", "n_samples = 8"))
    corpus.generate(spec, out, workers=1, progress=False)
    return out, spec


def test_inner_race_ball_and_multiple_corpus(mixed):
    out, spec = mixed
    df = load(out).set_index("sample_id").sort_index()
    plan = spec.plan().set_index("sample_id")
    assert set(df.fault) >= {"inner_race", "ball", "multiple"}
    for col in ("fault", "rpm", "rpm_start", "rpm_end", "speed_profile", "load_angle_deg", "defect_length_mm",
                "defect_profile", "rotating_load_n", "rotating_load_angle_deg"):
        assert (df[col] == plan[col]).all() or ((df[col] == plan[col]) | df[col].isna() & plan[col].isna()).all(), col
    for i, r in df.iterrows():
        p = plan.loc[i]
        kinds = [d["kind"] for d in r.defects]
        assert kinds == [k for k in (p.defect_kind, p.defect2_kind) if isinstance(k, str)]
        for d, prefix in zip(r.defects, ("defect_", "defect2_"), strict=False):
            assert d["length_mm"] == p[prefix + "length_mm"] and d["profile"] == p[prefix + "profile"]
            assert d["ball"] == (int(p.defect_ball) if d["kind"] == "ball" else -1)
        races = {e["race"] for e in r.events}
        assert {e["defect"] for e in r.events} <= set(range(len(kinds)))
        if r.fault == "healthy":
            assert len(r.events) == 0
            continue
        assert {e["defect"] for e in r.events} == set(range(len(kinds))), (i, r.fault)  # every defect is met
        assert races <= {"outer", "inner"}
        for e in r.events:  # a race defect's passes are with its own race; a ball's with both
            kind = kinds[e["defect"]]
            assert e["race"] == {"outer_race": "outer", "inner_race": "inner"}.get(kind, e["race"])
        if r.fault == "ball":
            assert races == {"outer", "inner"}, i


def test_regenerate_rebuilds_a_multiple_defect_row_exactly(mixed):
    out, _ = mixed
    df = load(out).set_index("sample_id")
    i = int(df.index[df.fault == "multiple"][0])
    row = corpus.regenerate(out, i)
    np.testing.assert_array_equal(row["signal"], df.loc[i, "signal"])
    np.testing.assert_array_equal(row["clean"], df.loc[i, "clean"])
    assert [d["kind"] for d in row["defects"]] == [d["kind"] for d in df.loc[i, "defects"]]
    assert len(row["events"]) == len(df.loc[i, "events"]) and all(
        a["defect"] == b["defect"] and a["race"] == b["race"] and a["t_entry"] == b["t_entry"]
        for a, b in zip(row["events"], df.loc[i, "events"], strict=True))
    for k in ("fault", "rpm", "rpm_start", "rpm_end", "speed_profile", "load_angle_deg", "defect_ball"):
        assert row[k] == df.loc[i, k] or (math.isnan(row[k]) and math.isnan(df.loc[i, k])), k
