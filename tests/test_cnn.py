"""CNN baselines: order-grid preprocessing, detection on the quick corpus, seeding, early stopping, conformal
intervals, streaming from shards, refusals and the JSON + safetensors state."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("sklearn")

from safetensors.numpy import load_file, save_file  # noqa: E402
from sklearn.base import clone  # noqa: E402

from spallsim.datasets import TorchWindows, load  # noqa: E402
from spallsim.gen import Bearing, generate, load_preset  # noqa: E402
from spallsim.models.cnn import CNNClassifier, CNNRegressor, Preprocessing  # noqa: E402

B6205 = Bearing.from_catalog("6205")
FAST = dict(max_epochs=15, patience=15)  # the quick corpus is learnt in a few epochs: 12/12 after 10


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    # other work shares the machine's cores; one thread also keeps the timings steady
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    generate(load_preset("quick"), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def frames(quick):
    df = load(quick)
    return df[df.split == "train"].reset_index(drop=True), df[df.split != "train"].reset_index(drop=True)


@pytest.fixture(scope="module")
def classifier(frames):
    train, _ = frames
    return CNNClassifier(**FAST).fit(train, train.fault)


@pytest.fixture(scope="module")
def regressor(quick):
    # raw, streamed every epoch: the fit_corpus path that holds no training window beyond a batch
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # 4 calibration rows: tested below
        return CNNRegressor(**FAST).fit_corpus(quick)


def bursts(rate_hz, duration_s, fs, carrier_hz=2500.0, seed=0):
    """Decaying bursts at carrier_hz repeating at rate_hz in white noise: an amplitude-modulated resonance."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s * fs)) / fs
    x = 0.3 * rng.normal(size=t.size)
    tau = 3 / carrier_hz
    for t0 in np.arange(rng.uniform(0, 1 / rate_hz), duration_s, 1 / rate_hz):
        dt = t - t0
        on = (dt >= 0) & (dt < 8 * tau)
        x[on] += np.exp(-dt[on] / tau) * np.sin(2 * np.pi * carrier_hz * dt[on])
    return x


def rows(signals, fs, rpm, **labels):
    return pd.DataFrame([dict(signal=np.asarray(s, np.float32), fs_hz=fs, rpm=rpm, **labels) for s in signals])


# --- preprocessing ---------------------------------------------------------------------------------------------

def test_envelope_grid_puts_the_bpfo_line_at_its_order_whatever_the_speed_and_rate():
    prep = Preprocessing("envelope", fs_hz=24000.0, n_samples=12000)  # 0.5 s at the model's rate
    bpfo = B6205.fault_frequencies(1000.0).orders()["bpfo"]
    below_2x = prep.orders < 1.9 * bpfo  # harmonics of a pulse train are as tall as the fundamental
    for rpm in (900.0, 1750.0):
        for fs in (12000.0, 48000.0):  # up- and down-sampled to the model's rate
            x = bursts(bpfo * rpm / 60, 0.5, fs)
            f = prep.features([x], fs, rpm)[0]
            assert f.shape == prep.orders.shape
            peak = np.argmax(np.where(below_2x, f, -np.inf))
            # within one grid step (0.05): the SES bins themselves are 0.067-0.13 orders apart here
            assert abs(prep.orders[peak] - bpfo) <= 0.05, (rpm, fs, prep.orders[peak])
            assert f[peak] > 1.0  # over 10x the row's median background


def test_a_running_median_background_leaves_only_the_lines():
    """Divided by a 1-order running median, the envelope grid of bursts at BPFO is 0 (log10 1) away from the
    lines, below and far above BPFO, and the BPFO line stands over 10x its neighbourhood."""
    rpm, bpfo = 1500.0, B6205.fault_frequencies(1000.0).orders()["bpfo"]
    x = bursts(bpfo * rpm / 60, 0.5, 24000.0)
    prep = Preprocessing("envelope", 24000.0, 12000, background_orders=1.0)
    f, o = prep.features([x], 24000.0, rpm)[0], prep.orders
    off_line = np.all([np.abs(o - k * bpfo) > 0.3 for k in range(1, 6)], axis=0)
    assert abs(np.median(f[off_line & (o < 1.5)])) < 0.1 and abs(np.median(f[off_line & (o > 12)])) < 0.1
    peak = np.argmin(np.abs(o - bpfo))
    assert f[peak - 1:peak + 2].max() > 1.0


def test_log_grid_shifts_a_slipping_comb_of_harmonics_by_one_amount():
    """On the logarithmic grid a cage slip e moves BPFO's first three harmonics by the same ln(1/(1-e)) / log_step
    cells (4 for 2 % at 0.5 % cells), where on the linear grid harmonic k moves k times as far. 4 s windows and a
    0.01-order linear grid, so that neither the SES bins (0.01 orders) nor the grid is coarser than a cell at BPFO."""
    rpm, bpfo = 1500.0, B6205.fault_frequencies(1000.0).orders()["bpfo"]
    grid = dict(background_orders=1.0, order_resolution=0.01)
    log = Preprocessing("envelope", 24000.0, 96000, log_step=0.005, **grid)
    edges = log.log_edges
    assert edges[0] == pytest.approx(0.25) and edges[-1] >= 20.0 > edges[-2]
    assert np.allclose(np.diff(np.log(edges)), 0.005) and log.n_inputs == edges.size - 1 == log.orders.size

    def peaks(prep, slip):
        f, o = prep.features([bursts(bpfo * (1 - slip) * rpm / 60, 4.0, 24000.0)], 24000.0, rpm)[0], prep.orders
        return np.array([np.argmax(np.where(np.abs(o / (k * bpfo) - 1) < 0.04, f, -np.inf)) for k in (1, 2, 3)])

    shift = peaks(log, 0.0) - peaks(log, 0.02)
    assert np.all(np.abs(shift - np.log(1 / 0.98) / 0.005) <= 1), shift
    linear = Preprocessing("envelope", 24000.0, 96000, **grid)
    assert np.all(np.abs(peaks(linear, 0.0) - peaks(linear, 0.02) - 0.02 * bpfo * np.arange(1, 4) / 0.01) <= 1)


def test_raw_representation_is_resampled_cut_and_standardised():
    prep = Preprocessing("raw", fs_hz=12000.0, n_samples=3000)
    x = 5 + 2 * np.random.default_rng(0).normal(size=15000)  # 0.3125 s at 48 kHz: 3750 at 12 kHz
    f = prep.features([x], 48000.0)[0]
    assert f.shape == (3000,)
    assert abs(f.mean()) < 1e-5 and abs(f.std() - 1) < 1e-5


# --- classifier ------------------------------------------------------------------------------------------------

def test_classifier_separates_healthy_from_outer_race_on_held_out_rows(classifier, frames):
    _, held_out = frames
    accuracy = np.mean(classifier.predict(held_out) == held_out.fault.to_numpy())
    assert accuracy >= 10 / 12  # measured 12/12 for seeds 0-2; chance is ~1/2
    p = classifier.predict_proba(held_out)
    assert p.shape == (len(held_out), 2) and np.allclose(p.sum(axis=1), 1)
    assert list(classifier.classes_) == ["healthy", "outer_race"]
    assert classifier.input_spec_ == dict(fs_hz=48000.0, n_samples=12000, representation="envelope")


def test_classifier_learns_more_than_two_classes():
    # one class per fault order (BPFO, 2 x BSF, BPFI of the 6205) and noise, at speeds spread over 1200-1800 rpm:
    # the envelope grid puts each class's line at its order, whatever the speed
    orders = B6205.fault_frequencies(1000.0).orders()
    lines = {"outer_race": orders["bpfo"], "ball": 2 * orders["bsf"], "inner_race": orders["bpfi"]}

    def make(seeds):
        frames, labels = [], []
        for s in seeds:
            rpm = 1200.0 + 600.0 * ((0.37 * s) % 1.0)
            for fault, order in lines.items():
                frames.append(rows([bursts(order * rpm / 60, 0.5, 12000.0, seed=s)], 12000.0, rpm))
                labels.append(fault)
            noise = 0.3 * np.random.default_rng(s).normal(size=6000)
            frames.append(rows([noise], 12000.0, rpm))
            labels.append("healthy")
        return pd.concat(frames, ignore_index=True), np.array(labels)

    (X, y), (Xt, yt) = make(range(20)), make(range(100, 103))
    clf = CNNClassifier(**FAST).fit(X, y)
    assert list(clf.classes_) == ["ball", "healthy", "inner_race", "outer_race"]
    assert np.mean(clf.predict(Xt) == yt) >= 10 / 12  # chance is 1/4; measured 10, 10 and 11 for seeds 0-2
    p = clf.predict_proba(Xt)
    assert p.shape == (len(Xt), 4) and np.allclose(p.sum(axis=1), 1)
    assert clf.net_.head[-1].out_features == 4


def test_same_seed_same_model_other_seed_another(frames):
    train, held_out = frames
    fit = lambda seed: CNNClassifier(max_epochs=3, random_state=seed).fit(train, train.fault)
    a, b, c = fit(0), fit(0), fit(1)
    assert np.array_equal(a.predict_proba(held_out), b.predict_proba(held_out))
    assert a.history_ == b.history_
    assert not np.allclose(a.predict_proba(held_out), c.predict_proba(held_out))


def test_progress_bar_counts_epochs(frames, capsys):
    train, _ = frames
    CNNClassifier(max_epochs=2, progress=True).fit(train, train.fault)
    err = capsys.readouterr().err
    assert "CNNClassifier" in err and "2/2" in err


def test_early_stopping_keeps_the_best_epoch():
    # labels that are noise: the net memorises the training rows and the validation loss rises
    rng = np.random.default_rng(3)
    X = rows([rng.normal(size=3000) for _ in range(40)], 12000.0, 1200.0)
    y = rng.choice(["a", "b"], size=40)
    # its best epoch is 5, not the first: the linear grid and weaker regularisation than the defaults (with
    # which this noise is best at epoch 0 on some CPUs)
    kw = dict(learning_rate=1e-2, patience=5, max_epochs=60, random_state=1, dropout=0.2, weight_decay=1e-4,
              log_step=0.0)
    stopped = CNNClassifier(**kw).fit(X, y)
    n = len(stopped.history_["val_loss"])
    assert stopped.best_epoch_ == int(np.argmin(stopped.history_["val_loss"]))
    assert n == stopped.best_epoch_ + 6 < 60  # stopped `patience` epochs after the best
    # the same seed trained to the best epoch only has the weights early stopping kept
    truncated = CNNClassifier(**{**kw, "max_epochs": stopped.best_epoch_ + 1}).fit(X, y)
    assert np.array_equal(stopped.predict_proba(X), truncated.predict_proba(X))
    assert stopped.best_epoch_ >= 1
    earlier = CNNClassifier(**{**kw, "max_epochs": stopped.best_epoch_}).fit(X, y)
    assert not np.allclose(stopped.predict_proba(X), earlier.predict_proba(X))


def test_fit_corpus_streams_the_shards_through_the_same_preprocessing(quick, frames):
    train, held_out = frames
    model = CNNClassifier(**FAST).fit_corpus(quick)
    assert np.mean(model.predict(held_out) == held_out.fault.to_numpy()) >= 10 / 12
    # the normalisation fitted from streamed batches is the one of the in-memory rows
    ref = model.preprocessing_.fitted(model.preprocessing_.features(list(train.signal), train.fs_hz, train.rpm))
    assert np.isclose(model.preprocessing_.offset, ref.offset, rtol=1e-6)
    assert np.isclose(model.preprocessing_.scale, ref.scale, rtol=1e-6)


def test_torch_windows_yields_row_columns_aligned_with_the_windows(quick):
    df = load(quick, split="train")
    plain = next(iter(TorchWindows(quick, "train", batch_size=5)))
    assert len(plain) == 2  # without columns: (X, y) as before
    X, y, extra = next(iter(TorchWindows(quick, "train", batch_size=5, columns=["rpm", "fs_hz"])))
    assert set(extra) == {"rpm", "fs_hz"} and len(extra["rpm"]) == len(X) == 5
    for x, rpm in zip(X.numpy(), extra["rpm"], strict=True):
        row = df[df.rpm == rpm]
        assert len(row) == 1 and np.array_equal(row.signal.iloc[0], x)
    with pytest.raises(ValueError, match="columns='rmp'"):
        TorchWindows(quick, "train", columns=["rmp"])


# --- regressor -------------------------------------------------------------------------------------------------

def test_regressor_trains_on_finite_lengths_and_calibrates_its_interval(regressor, quick):
    val = load(quick, split="validation")
    val = val[np.isfinite(val.defect_length_mm)]
    assert len(regressor.conformal_scores_) == len(val) == 4  # healthy rows (NaN length) left out
    assert regressor.input_spec_["representation"] == "raw"
    y = val.defect_length_mm.to_numpy()
    point = regressor.predict(val)
    for alpha in (0.2, 0.5, 0.8):
        iv = regressor.predict_interval(val, alpha=alpha)
        assert np.all((iv[:, 0] <= point) & (point <= iv[:, 1]))
        # split conformal, on its own rows; one row lies on the boundary, up to float32 rounding of log(y)
        covered = (iv[:, 0] <= y * (1 + 1e-6)) & (y <= iv[:, 1] * (1 + 1e-6))
        assert np.mean(covered) >= 1 - alpha
    narrow, wide = regressor.predict_interval(val, alpha=0.8), regressor.predict_interval(val, alpha=0.2)
    assert np.all(wide[:, 0] <= narrow[:, 0]) and np.all(wide[:, 1] >= narrow[:, 1])
    assert np.array_equal(regressor.predict_interval(val), regressor.predict_interval(val, alpha=0.1))


def test_too_few_calibration_rows_warn(quick):
    with pytest.warns(UserWarning, match="4 validation rows"):
        CNNRegressor(representation="envelope", max_epochs=2).fit_corpus(quick)


# --- refusals, sklearn, state ----------------------------------------------------------------------------------

def test_rows_the_model_cannot_take_are_refused_by_field(classifier, frames):
    _, held_out = frames
    short = held_out.head(2).assign(signal=[s[:9000] for s in held_out.signal.head(2)])
    with pytest.raises(ValueError, match=r"signal of row 0 has 9000 samples.*>= 12000"):
        classifier.predict(short)
    with pytest.raises(ValueError, match="'rpm'"):
        classifier.predict(held_out.drop(columns="rpm"))
    with pytest.raises(ValueError, match="fs_hz=0"):
        classifier.predict(held_out.head(1).assign(fs_hz=0.0))
    # 0.25 s at 12 kHz is 12000 samples at the model's 48 kHz: accepted
    slow = held_out.head(1).assign(signal=[held_out.signal.iloc[0][::4]], fs_hz=12000.0)
    assert classifier.predict(slow).shape == (1,)
    with pytest.raises(ValueError, match="representation='spectrum'"):
        CNNClassifier(representation="spectrum").fit(held_out, held_out.fault)
    with pytest.raises(ValueError, match=r"^log_step=0\.2 is out of range; valid range is \[0, 0\.1\]"):
        CNNClassifier(log_step=0.2).fit(held_out, held_out.fault)
    with pytest.raises(ValueError, match=r"^max_order=0\.4 is out of range for log_step=0\.005; valid range is > 0\.5"):
        CNNClassifier(max_order=0.4, background_orders=0.2).fit(held_out, held_out.fault)


def test_clone_and_params():
    est = CNNRegressor(channels=(8, 8), interval_alpha=0.2, random_state=7)
    twin = clone(est)
    assert twin.get_params() == est.get_params() and twin is not est
    assert CNNClassifier().get_params()["representation"] == "envelope"
    assert CNNRegressor().get_params()["representation"] == "raw"


@pytest.mark.parametrize("name", ["classifier", "regressor"])
def test_state_round_trip_through_json_and_safetensors(name, request, frames, tmp_path):
    est = request.getfixturevalue(name)
    _, held_out = frames
    config, arrays = est.to_state()
    assert all(a.dtype == np.float32 for a in arrays.values())
    save_file(arrays, str(tmp_path / "w.safetensors"))
    back = type(est).from_state(json.loads(json.dumps(config, allow_nan=False)),
                                load_file(str(tmp_path / "w.safetensors")))
    assert back.get_params() == est.get_params()
    assert back.input_spec_ == est.input_spec_ and back.history_ == est.history_
    assert back.best_epoch_ == est.best_epoch_
    assert np.array_equal(back.predict(held_out), est.predict(held_out))
    if name == "classifier":
        assert np.array_equal(back.predict_proba(held_out), est.predict_proba(held_out))
    else:
        assert np.array_equal(back.predict_interval(held_out), est.predict_interval(held_out))


def test_torch_windows_refuse_a_class_outside_the_given_ones(quick_corpus):
    """A validation class the training split lacks is named at construction, not met as a KeyError mid-epoch."""
    with pytest.raises(ValueError) as info:
        TorchWindows(quick_corpus, "train", label="fault", classes=["healthy"])
    assert str(info.value) == ("fault='outer_race' occurs in split 'train' but is not one of the classes "
                               "['healthy'] (a class the training split lacks)")
    assert TorchWindows(quick_corpus, "train", label="fault").classes == ["healthy", "outer_race"]


def test_a_model_saved_before_the_running_median_and_the_log_grid_keeps_both(classifier):
    config, arrays = classifier.to_state()
    for key in ("background_orders", "log_step"):
        del config["params"][key], config["preprocessing"][key]
    old = CNNClassifier.from_state(config, arrays)
    assert old.background_orders == 0.0 and old.preprocessing_.background_orders == 0.0
    assert old.log_step == 0.0 and old.preprocessing_.n_inputs == 400  # the linear grid, 0.05-20 orders
    assert classifier.background_orders == 1.0 and classifier.log_step == 0.005
