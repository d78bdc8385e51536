"""Corpus generation: layout, schema, reproducibility (workers, resume, regenerate), refusals, readers."""

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from spallsim.datasets import load, load_arrays, open_dataset
from spallsim.gen import corpus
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
            "contact_angle_deg", "bpfo_hz", "bpfi_hz", "bsf_hz", "ftf_hz", "events"]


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
