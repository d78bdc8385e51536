"""The benchmark suite: tasks, frozen manifests, predictions checks, scores, the CLI and the stored baselines.

The corpora are the small versions of the tasks (``baselines.small_task``): their rows are the first rows of the
frozen corpora, so preparing them verifies them against the shipped manifests.
"""

import dataclasses
import json
import warnings

import numba
import numpy as np
import pandas as pd
import pytest

from spallsim import cli
from spallsim.bench import baselines, corpus, load_task, manifest, scoring
from spallsim.bench import cli as bench_cli
from spallsim.datasets.cwru import DEFAULT_DIR

HAVE_CWRU = (DEFAULT_DIR / "normal_0_97.mat").is_file()
TASKS = ["detect", "fault-type", "size", "events"] + (["sim2real", "sim2real-type"] if HAVE_CWRU else [])


def bench(argv) -> list[str]:
    """``spallsim bench ...`` as spallsim.cli wires it: add_parser on the sub-commands, then run."""
    parser = cli._Parser(prog="spallsim")
    bench_cli.add_parser(parser.add_subparsers(dest="command", required=True, parser_class=cli._Parser))
    return bench_cli.run(parser.parse_args(["bench", *argv]))


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """Task name -> (small task, its prepared and verified folder, prepare()'s info)."""
    root = tmp_path_factory.mktemp("bench")
    out = {}
    for name in TASKS:
        task = baselines.small_task(name)
        out[name] = (task, root / name, corpus.prepare(task, root / name, workers=1, progress=False))
    return out


def perfect(task) -> pd.DataFrame:
    """Predictions equal to the stored ground truth."""
    truth = manifest.truth_frame(task)
    pred = truth[["sample_id"]].copy()
    if task.name == "detect":
        pred["fault"] = truth["fault"]
        pred["score"] = (truth["fault"] != "healthy").astype(float)
    elif task.name in ("fault-type", "sim2real-type"):
        pred["fault"] = truth["fault"]
    elif task.name == "size":
        pred["defect_length_mm"] = truth["defect_length_mm"]
        pred["lower_mm"], pred["upper_mm"] = 0.9 * truth["defect_length_mm"], 1.1 * truth["defect_length_mm"]
    elif task.name == "events":
        pred["t_entry"], pred["t_exit_impact"] = truth["t_entry"], truth["t_exit_impact"]
    else:
        pred["score"] = (truth["fault"] != "healthy").astype(float)
    return pred


# --- tasks -----------------------------------------------------------------------------------------------------

def test_list_shows_every_task_available():
    lines = bench(["list"])
    text = "\n".join(lines)
    for name in ("detect", "fault-type", "size", "events", "sim2real", "sim2real-type"):
        assert f"| {name} |" in text
    assert "NOT YET AVAILABLE" not in text
    assert "560 windows of 0.5 s (320 train, 240 test)" in text
    row = next(line for line in lines if line.startswith("| fault-type |"))
    assert "640 windows of 0.5 s (400 train, 240 test)" in row and "| macro_f1 |" in row
    assert not row.endswith("| - |")  # a stored best baseline


def test_an_unavailable_task_is_refused_with_its_reason(tmp_path):
    task = dataclasses.replace(load_task("fault-type"), unavailable="needs something spallsim does not simulate")
    assert task.size_text() == "-"
    for call in (lambda: corpus.prepare(task, tmp_path / "x", progress=False),
                 lambda: scoring.score(task, tmp_path / "p.csv")):
        with pytest.raises(ValueError, match="not available yet: needs something spallsim does not simulate"):
            call()
    assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="did you mean 'detect'"):
        load_task("detcet")


def test_small_version_is_the_first_rows_of_the_frozen_corpus():
    full, small = load_task("size"), load_task("size", n_samples={"train": 5, "test": 3})
    for part in ("train", "test"):
        pd.testing.assert_frame_equal(small.specs[part].plan(), full.specs[part].plan().head(len(small.specs[part]
                                                                                               .plan())))
    assert small.specs["test"].n_samples == 3 and not small.is_full() and full.is_full()
    with pytest.raises(ValueError, match=r"n_samples\['test'\]=999 is out of range"):
        load_task("size", n_samples={"test": 999})


@pytest.mark.parametrize("name", ["detect", "fault-type"])
def test_test_ranges_lie_beyond_the_training_ranges(name):
    task = load_task(name)
    train, test = task.specs["train"], task.specs["test"]
    for get in (lambda s: s.operating.rpm, lambda s: s.operating.load_n, lambda s: s.sensor["snr_db"]):
        (lo, hi), (tlo, thi) = get(train).support(), get(test).support()
        assert tlo < lo and thi >= hi
    plan = test.plan()
    (r0, r1), (l0, l1) = train.operating.rpm.support(), train.operating.load_n.support()
    outside = ((plan.rpm < r0) | (plan.rpm > r1) | (plan.load_n < l0) | (plan.load_n > l1)
               | (plan.snr_db < train.sensor["snr_db"].support()[0]))
    assert 0.7 < outside.mean() < 0.9  # most test windows, not all: detect 84 %, fault-type 81 %


def test_fault_type_draws_four_classes_in_equal_shares_with_defects_every_part_holds():
    task = load_task("fault-type")
    for spec in task.specs.values():
        assert spec.faults == {c: 0.25 for c in scoring.FAULT_TYPE_CLASSES} and spec.bearings.names == ["6205", "6203"]
        # a ball defect below a 45 deg span of the smaller ball (6203: 2.65 mm)
        assert spec.defect.length_mm.support()[1] < min(spec.bearings.max_lengths_mm(["ball"]).values())
        counts = spec.plan()["fault"].value_counts()
        assert set(counts.index) == set(scoring.FAULT_TYPE_CLASSES) and counts.min() >= 0.2 * spec.n_samples
    small = baselines.small_task("fault-type")
    for part in ("train", "test"):  # the small version the tests train and score on holds every class
        assert set(small.specs[part].plan()["fault"]) == set(scoring.FAULT_TYPE_CLASSES)


# --- prepare and verify ----------------------------------------------------------------------------------------

def test_prepare_verifies_against_the_frozen_manifest(prepared):
    for name, (task, folder, info) in prepared.items():
        assert info["task"] == name and set(info["verification"]) == {"train", "test"}
        for v in info["verification"].values():
            assert v["max_deviation"] <= manifest.RTOL_WINDOW and v["median_deviation"] <= manifest.RTOL_MEDIAN
        assert len(corpus.load_split(folder, "test", columns=["sample_id"])) == len(manifest.truth_frame(task))
    task, folder, _ = prepared["detect"]
    assert len(corpus.load_split(folder, "train")) + len(corpus.load_split(folder, "validation")) == 40


def test_prepare_completes_its_own_folder_and_refuses_another_task(prepared, tmp_path):
    task, folder, info = prepared["events"]
    assert corpus.prepare(task, folder, workers=1, progress=False) == info  # nothing left to generate
    with pytest.raises(ValueError, match="holds task 'events'"):
        corpus.prepare(baselines.small_task("detect"), folder, progress=False)
    with pytest.raises(ValueError, match="from the full task only"):
        corpus.freeze(task, folder, path=tmp_path / "manifest.json")


def test_verification_catches_changed_labels_signals_and_events(prepared, monkeypatch):
    monkeypatch.setattr(manifest, "chaotic_fraction", lambda: manifest.CHAOTIC_FRACTION)  # any CPU: 1 of 40
    task, folder, _ = prepared["events"]
    frame = corpus._read_part(folder, "train")
    frozen = json.loads(json.dumps(manifest.load_manifest(task)["parts"]["train"]))
    n = task.specs["train"].n_samples
    assert manifest.compare_part("train", frozen, frame, n)[1] == []
    bad = json.loads(json.dumps(frozen))
    bad["labels"][3] = "0" * 16
    bad["signal_rms_g"][5] = [v * 1.1 for v in bad["signal_rms_g"][5]]
    k = next(i for i, e in enumerate(bad["events"]) if e[0] > 0)
    bad["events"][k][0] += 1
    problems = "\n".join(manifest.compare_part("train", bad, frame, n)[1])
    assert "labels of 1 window(s) differ" in problems and "(sample_id 3)" in problems
    assert "signal of 1 window(s) deviates by up to 0.0" in problems and "(sample_id 5)" in problems
    assert f"event counts of 1 window(s) differ (sample_id {k})" in problems
    # the same noise re-drawn everywhere: every window within the per-window bound, the median far beyond
    drift = json.loads(json.dumps(frozen))
    drift["signal_rms_g"] = [[v * 1.01 for v in row] for row in drift["signal_rms_g"]]
    assert "median deviation" in "\n".join(manifest.compare_part("train", drift, frame, n)[1])
    assert "holds 40 windows where the manifest has 39" in manifest.compare_part("train", frozen, frame, 39)[1][0]
    # one window of 40 whose dynamics alone differ (a chaotic one) is reported, not refused; two are refused
    one = json.loads(json.dumps(frozen))
    one["labels"][k], one["events"][k][0] = "0" * 16, one["events"][k][0] + 1
    summary, problems = manifest.compare_part("train", one, frame, n)
    assert problems == [] and summary["chaotic"] == [k]
    assert summary["max_deviation"] <= manifest.RTOL_WINDOW
    two = json.loads(json.dumps(one))
    two["signal_rms_g"][5] = [v * 1.1 for v in two["signal_rms_g"][5]]
    assert len(manifest.compare_part("train", two, frame, n)[1]) == 3


def test_a_failed_verification_names_the_versions_that_differ(prepared, monkeypatch):
    monkeypatch.setattr(manifest, "chaotic_fraction", lambda: manifest.CHAOTIC_FRACTION)  # any CPU: 1 of 40
    task, folder, _ = prepared["events"]
    frozen = json.loads(json.dumps(manifest.load_manifest(task)))
    frozen["frozen_on"]["numba"] = "0.1.0"
    for k in (3, 4, 5):  # more than the chaotic windows tolerated
        frozen["parts"]["train"]["labels"][k] = "0" * 16
    with pytest.raises(ValueError) as info:
        corpus.verify_task(task, folder, frozen)
    assert str(info.value).splitlines()[-1].startswith(f"versions differ from the manifest's: numba {numba.__version__}"
                                                       " here (frozen with 0.1.0)")


# --- predictions files -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("change, message", [
    (lambda p: p.iloc[1:], r"lack 1 of the 16 test windows of detect: sample_id 0"),
    (lambda p: pd.concat([p, p.iloc[:2]]), r"list sample_id 0, 1 more than once"),
    (lambda p: p.assign(sample_id=p["sample_id"] + 1000), r"16 sample_id\(s\) that are not test windows"),
    (lambda p: p.rename(columns={"score": "scroe"}), r"unknown column 'scroe'; did you mean 'score'\?"),
    (lambda p: p.drop(columns=["fault"]), r"lack the column 'fault' \(task detect takes sample_id, fault and "
                                          r"optionally score\)"),
    (lambda p: p.assign(fault="faulty"), r"fault holds 'faulty' .* valid values are 'healthy', 'outer_race'"),
    (lambda p: p.assign(score=np.nan), r"score holds 16 missing or non-numeric value"),
    (lambda p: p.assign(sample_id=p["sample_id"] + 0.5), r"sample_id holds 16 value\(s\) that are not integers"),
])
def test_bad_predictions_are_refused_with_one_line(change, message):
    task = baselines.small_task("detect")
    with pytest.raises(ValueError, match=message) as err:
        scoring.score(task, change(perfect(task)))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("change, message", [
    (lambda p: p.assign(fault="multiple"), r"fault holds 'multiple' .* valid values are 'healthy', 'outer_race', "
                                           r"'inner_race', 'ball'"),
    (lambda p: p.assign(score=1.0), r"unknown column 'score' \(task fault-type takes sample_id, fault\)"),
])
def test_bad_fault_type_predictions_are_refused(change, message):
    task = baselines.small_task("fault-type")
    with pytest.raises(ValueError, match=message):
        scoring.score(task, change(perfect(task)))


def test_bad_size_and_event_predictions(tmp_path):
    size, events = baselines.small_task("size"), baselines.small_task("events")
    with pytest.raises(ValueError, match="lower_mm without upper_mm"):
        scoring.score(size, perfect(size).drop(columns=["upper_mm"]))
    with pytest.raises(ValueError, match="lower_mm exceeds upper_mm in 16 row"):
        scoring.score(size, perfect(size).rename(columns={"lower_mm": "upper_mm", "upper_mm": "lower_mm"}))
    pred = perfect(events).astype({"t_entry": object})
    pred.at[0, "t_entry"] = "0.1, 0.2"
    with pytest.raises(ValueError, match=r"t_entry of sample_id 0 is '0.1, 0.2', not a JSON array"):
        scoring.score(events, pred)
    with pytest.raises(ValueError, match=r"must end in .parquet or .csv"):
        scoring.score(events, tmp_path / "p.txt")
    with pytest.raises(ValueError, match=r"p.csv' does not exist"):
        scoring.score(events, tmp_path / "p.csv")


# --- scores ----------------------------------------------------------------------------------------------------

def test_perfect_predictions_score_perfectly():
    for name in TASKS:
        task = baselines.small_task(name)
        m = scoring.score(task, perfect(task))["metrics"]
        expected = {"detect": {"macro_f1": 1.0, "auroc": 1.0}, "fault-type": {"macro_f1": 1.0, "accuracy": 1.0},
                    "size": {"mae_mm": 0.0, "coverage": 1.0},
                    "events": {"f1": 1.0, "median_abs_error_ms": 0.0}, "sim2real": {"auroc_mean": 1.0},
                    "sim2real-type": {"macro_f1": 1.0, "accuracy": 1.0}}[name]
        assert {k: m[k] for k in expected} == pytest.approx(expected)


def test_event_matching_is_one_to_one_within_the_tolerance():
    err = scoring.match_events([0.010, 0.020], [0.0101, 0.0102, 0.0204, 0.030], 0.25e-3)
    assert err == pytest.approx([1e-4])  # 0.0102 loses 0.010 to the closer 0.0101; 0.0204 is 0.4 ms off
    assert scoring.match_events([], [0.1], 1e-3).size == 0


def test_curves_bin_the_metric_by_condition():
    task = baselines.small_task("size")
    pred = perfect(task).assign(defect_length_mm=lambda p: p["defect_length_mm"] * 1.5)
    scores = scoring.score(task, pred)
    assert set(scores["curves"]) == {"snr_db", "rpm", "defect_length_mm"}
    rows = scores["curves"]["defect_length_mm"]
    assert sum(r["n"] for r in rows) == 16
    assert all(r["mae_mm"] == pytest.approx(0.5 * 0.5 * (r["lo"] + r["hi"]), rel=0.5) for r in rows)
    assert scores["metrics"]["bias_mm"] > 0


def test_fault_type_scores_macro_f1_over_four_classes_with_the_confusion_matrix(tmp_path):
    task = load_task("fault-type")
    truth = manifest.truth_frame(task)
    pred = perfect(task)
    inner = (truth["fault"] == "inner_race").to_numpy()
    pred.loc[inner, "fault"] = "ball"  # every inner race taken for a ball
    scores = scoring.score(task, pred)
    m = scores["metrics"]
    n_inner, n_ball = int(inner.sum()), int((truth["fault"] == "ball").sum())
    f1_ball = 2 * n_ball / (2 * n_ball + n_inner)
    assert m["f1_inner_race"] == 0.0 and m["f1_ball"] == pytest.approx(f1_ball)
    assert m["macro_f1"] == pytest.approx((2 + f1_ball) / 4) and m["accuracy"] == pytest.approx(1 - n_inner / 240)
    confusion = {r["true"]: r for r in scores["details"]["confusion"]}
    assert list(confusion) == list(scoring.FAULT_TYPE_CLASSES)
    assert confusion["inner_race"]["pred ball"] == n_inner and confusion["inner_race"]["pred inner_race"] == 0
    assert sum(v for r in confusion.values() for k, v in r.items() if k != "true") == 240
    per_class = {r["class"]: r for r in scores["details"]["per_class"]}
    assert per_class["inner_race"]["recall"] == 0.0 and per_class["ball"]["recall"] == 1.0
    assert set(scores["curves"]) == {"snr_db", "rpm", "load_n", "defect_length_mm"}
    from spallsim.bench.report import leaderboard_lines, write_report

    lines = leaderboard_lines(task, scores, name="mine")
    assert lines[1].startswith("| model | macro_f1 | accuracy | f1_healthy | f1_outer_race | f1_inner_race | f1_ball |")
    assert [line.split(" ")[1] for line in lines[4:]] == list(baselines.BASELINES["fault-type"])
    text = write_report(task, scores, tmp_path / "report", title="mine").read_text()
    assert "## confusion" in text and "| inner_race | 0 | 0 | 0 |" in text and "## per class" in text


@pytest.mark.skipif(not HAVE_CWRU, reason="needs the CWRU recordings")
def test_sim2real_type_scores_the_ten_records_each_by_its_own_class():
    task = load_task("sim2real-type")
    truth = manifest.truth_frame(task)
    assert sorted(truth["record"].unique()) == sorted([task.real["healthy"], *task.real["records"]])
    assert set(truth["fault"]) == set(scoring.FAULT_TYPE_CLASSES)
    pred = perfect(task)
    ball = (truth["fault"] == "ball").to_numpy()
    pred.loc[ball, "fault"] = "healthy"  # every ball window missed
    scores = scoring.score(task, pred)
    n_ball, n_healthy = int(ball.sum()), int((truth["fault"] == "healthy").sum())
    assert scores["metrics"]["f1_ball"] == 0.0
    assert scores["metrics"]["f1_healthy"] == pytest.approx(2 * n_healthy / (2 * n_healthy + n_ball))
    per_record = {r["record"]: r for r in scores["details"]["per_record"]}
    assert sum(r["windows"] for r in per_record.values()) == len(truth)
    for record in (122, 189, 226):
        assert per_record[record]["accuracy"] == 0.0
        assert per_record[record]["pred healthy"] == per_record[record]["windows"]
    assert per_record[238]["accuracy"] == 1.0 and per_record[238]["fault"] == "outer_race"


def test_cli_scores_a_csv_file_and_writes_the_report(tmp_path):
    task = baselines.small_task("events")
    pred = perfect(task)
    pred["t_entry"] = [json.dumps(list(t)) for t in pred["t_entry"]]
    pred["t_exit_impact"] = "[]"
    path = tmp_path / "pred.csv"
    pred.to_csv(path, index=False)
    scores = scoring.score(task, path)
    assert scores["metrics"]["precision"] == 1.0 and 0.4 < scores["metrics"]["recall"] < 0.6
    from spallsim.bench.report import leaderboard_lines, write_report

    lines = leaderboard_lines(task, scores, name="mine")
    assert lines[0].startswith("events (v1): 16 test windows; headline f1") and "| mine |" in lines[3]
    assert any(line.startswith("| timing") for line in lines)
    report = write_report(task, scores, tmp_path / "report", title="mine")
    text = report.read_text()
    assert "## f1 by snr_db" in text and "## per kind" in text
    assert {p.name for p in report.parent.glob("*.png")} == {"curve_snr_db.png", "curve_rpm.png",
                                                            "curve_defect_length_mm.png", "timing_errors.png"}


def test_cli_score_on_a_parquet_file(tmp_path):
    task = load_task("detect")
    path = tmp_path / "pred.parquet"
    perfect(task).to_parquet(path)
    lines = bench(["score", "detect", "--predictions", str(path)])
    assert lines[0] == "detect (v1): 240 test windows; headline macro_f1"
    assert lines[3].startswith("| predictions | 1 | 1 | 1 |")


def test_evaluate_fits_on_training_rows_and_hides_the_labels(prepared):
    from sklearn.base import BaseEstimator, ClassifierMixin

    task, folder, _ = prepared["detect"]

    class Spy(ClassifierMixin, BaseEstimator):
        def fit(self, X, y):
            self.fit_columns_, self.classes_ = set(X.columns), np.unique(y)
            return self

        def predict(self, X):
            self.predict_columns_ = set(X.columns)
            return np.where(X["rpm"] > 1200, "outer_race", "healthy")

    spy = Spy()
    scores = baselines.evaluate(spy, task, folder)
    assert {"fault", "events", "defect_length_mm"} <= spy.fit_columns_
    assert spy.predict_columns_ == set(baselines.INPUT_COLUMNS)
    assert 0 <= scores["metrics"]["macro_f1"] <= 1 and scores["metrics"]["auroc"] is None  # no predict_proba


# --- stored baselines ------------------------------------------------------------------------------------------

def test_stored_baselines_cover_every_task_and_rescore_to_their_numbers():
    stored = baselines.stored_baselines()
    for version in ("full", "small"):
        for name in ("detect", "fault-type", "size", "events", "sim2real", "sim2real-type"):
            results = stored[version][name]
            assert results["_task_hash"] == baselines.task_hash(name), f"{name}: task changed, rerun baselines"
            assert set(results) - {"_task_hash", "_data_digest", "_prepare_seconds"} == set(baselines.BASELINES[name])
            task = load_task(name) if version == "full" else baselines.small_task(name)
            for baseline, r in results.items():
                if not baseline.startswith("_") and r["status"] == "ok":
                    m = scoring.score(task, pd.DataFrame(r["predictions"]))["metrics"]
                    assert m == pytest.approx(r["metrics"], nan_ok=True), f"{name}/{baseline}: scoring changed"


def test_stored_baselines_are_not_stale(prepared):
    """Recompute the small version on the prepared small corpora: it must equal the stored small version, which
    the same run of ``spallsim bench baselines --store`` wrote beside the full numbers."""
    stored = baselines.stored_baselines()["small"]
    new = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, (task, folder, _) in prepared.items():
            new[name] = baselines.task_results(task, folder)
    assert baselines.compare_results(stored, new) == [], "stale: rerun spallsim bench baselines --store"


def _result(macro_f1, faults):
    return {"status": "ok", "params": {}, "metrics": {"macro_f1": macro_f1},
            "predictions": {"sample_id": list(range(len(faults))), "fault": list(faults)}}


def test_cpu_dependent_baselines_are_compared_by_score_the_others_by_prediction():
    """A CNN retrained on another CPU predicts other windows (torch's kernels differ); its score must stay within
    METRIC_ATOL. A deterministic baseline must predict what it did, up to MAX_CHANGED_WINDOWS windows."""
    same = {"_task_hash": "h", "_data_digest": "d"}
    stored = {"detect": {**same, "cnn": _result(0.80, "hhoo"), "envelope": _result(0.9, "hhoo")}}
    moved = {"detect": {**same, "cnn": _result(0.80 + baselines.METRIC_ATOL * 0.9, "ohoh"),
                        "envelope": _result(0.9, "hhoh")}}
    assert baselines.compare_results(stored, moved) == []
    worse = {"detect": {**same, "cnn": _result(0.80 - baselines.METRIC_ATOL * 1.1, "hhoo"),
                        "envelope": _result(0.9, "ohoh")}}
    problems = baselines.compare_results(stored, worse)
    assert len(problems) == 2 and problems[0].startswith("detect/cnn: macro_f1") and "detect/envelope" in problems[1]
    # other windows (an older CPU): the deterministic baselines too are held to their score, not their predictions
    other = {"detect": {**worse["detect"], "_data_digest": "e", "cnn": _result(0.80, "hhoo"),
                        "envelope": _result(0.9 - baselines.METRIC_ATOL * 0.9, "ohoh")}}
    assert baselines.compare_results(stored, other) == []
    other["detect"]["envelope"] = _result(0.9 - baselines.METRIC_ATOL * 1.1, "hhoo")
    assert baselines.compare_results(stored, other)[0].startswith("detect/envelope: macro_f1")


def test_fault_type_baselines_beat_chance_clearly():
    """Chance is a macro-F1 of 0.25 (four classes in equal shares). The stored small scores are the ones
    test_stored_baselines_are_not_stale recomputes, so these hold for the present code."""
    stored = baselines.stored_baselines()
    for version, floor in (("small", 0.6), ("full", 0.75)):
        results = stored[version]["fault-type"]
        for name in baselines.BASELINES["fault-type"]:
            assert results[name]["status"] == "ok" and results[name]["metrics"]["macro_f1"] >= floor, (version, name)


def test_storing_some_tasks_keeps_the_others():
    stored = {"version": "v1", "seconds": 200.0, "small_n_samples": baselines.SMALL_N_SAMPLES,
              "full": {"detect": {"a": 1}, "size": {"b": 2}}, "small": {"detect": {"a": 3}, "size": {"b": 4}}}
    new = {"version": "v1", "seconds": 30.0, "small_n_samples": baselines.SMALL_N_SAMPLES,
           "full": {"fault-type": {"c": 5}, "size": {"b": 6}}, "small": {"fault-type": {"c": 7}, "size": {"b": 8}}}
    merged = baselines.merged_baselines(stored, new)
    assert merged["full"] == {"detect": {"a": 1}, "size": {"b": 6}, "fault-type": {"c": 5}}
    assert merged["small"] == {"detect": {"a": 3}, "size": {"b": 8}, "fault-type": {"c": 7}}
    assert merged["seconds"] == 30.0 and stored["full"]["size"] == {"b": 2}  # the stored dict is left alone
    with pytest.raises(ValueError, match="recompute every task"):
        baselines.merged_baselines({**stored, "small_n_samples": {"train": 8, "test": 4}}, new)


def test_a_cpu_without_fma_allows_more_chaotic_windows(monkeypatch):
    import numba

    monkeypatch.setattr(numba.config, "CPU_NAME", "generic")
    assert not manifest.kernels_use_fma() and manifest.chaotic_fraction() == manifest.CHAOTIC_FRACTION_WITHOUT_FMA
    monkeypatch.setattr(numba.config, "CPU_NAME", None)
    monkeypatch.setattr(numba.config, "CPU_FEATURES", "+avx2,-fma")
    assert not manifest.kernels_use_fma()
    monkeypatch.setattr(numba.config, "CPU_FEATURES", "+avx2,+fma")
    assert manifest.kernels_use_fma() and manifest.chaotic_fraction() == manifest.CHAOTIC_FRACTION
