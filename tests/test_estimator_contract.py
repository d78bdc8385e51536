"""The scikit-learn estimator contract of the models, on corpus rows.

scikit-learn's own checks (``sklearn.utils.estimator_checks``) that need no data run as they are. Those that fit
and predict build a numeric X, which these estimators refuse (their X is a DataFrame of corpus rows: ``signal``,
``fs_hz``, ``rpm``, the bearing geometry); they are restated here on small synthetic rows, as tsml-py restates
them for time series: unfitted estimators raise NotFittedError, fit returns self and leaves the parameters and
the inputs alone, fitting twice gives the same predictions, clones and pickles behave, predictions do not depend
on the index, the order or the company of the rows.
"""

from __future__ import annotations

import copy
import pickle
import warnings

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("sklearn")

from sklearn.base import clone  # noqa: E402
from sklearn.ensemble import RandomForestRegressor  # noqa: E402
from sklearn.exceptions import NotFittedError  # noqa: E402
from sklearn.utils import estimator_checks as ec  # noqa: E402
from sklearn.utils.validation import check_is_fitted  # noqa: E402

from spallsim.gen import Bearing  # noqa: E402
from spallsim.models.envelope import (  # noqa: E402
    EnvelopeClassifier,
    EnvelopeFeatures,
    EnvelopeLineRule,
    EnvelopeRegressor,
)
from spallsim.models.event_detector import EventDetector  # noqa: E402
from spallsim.models.pass_size import PassSizeRegressor  # noqa: E402
from spallsim.models.timing_rule import TimingRuleEstimator  # noqa: E402

FS = 48000.0
RPM = 1800.0
B6205 = Bearing.from_catalog("6205")
# methods that use the fitted state, with the extra arguments they take
METHODS = ("predict", "predict_proba", "decision_function", "transform", "predict_interval", "line_heights",
           "detect")


def _cnn(name: str):
    pytest.importorskip("torch")
    from spallsim.models import cnn

    small = dict(max_epochs=2, patience=2, channels=(4,), batch_size=8)
    if name == "CNNClassifier":
        return cnn.CNNClassifier(**small)
    return cnn.CNNRegressor(**small, raw_stride=32)


# (estimator factory, target): the estimators of spallsim.models with parameters that keep each fit under a second
ESTIMATORS = {
    "EnvelopeFeatures": (lambda: EnvelopeFeatures(n_levels=3), None),
    "EnvelopeFeatures-timing": (lambda: EnvelopeFeatures(n_levels=3, n_harmonics=1, timing=True), None),
    "EnvelopeClassifier": (lambda: EnvelopeClassifier(n_levels=3), "fault"),
    "EnvelopeClassifier-augment": (lambda: EnvelopeClassifier(n_levels=3, augment={"copies": 1}), "fault"),
    "EnvelopeLineRule": (lambda: EnvelopeLineRule(n_levels=3), "fault"),
    "EnvelopeRegressor": (lambda: EnvelopeRegressor(
        n_levels=3, regressor=RandomForestRegressor(n_estimators=10, min_samples_leaf=2, random_state=0)), "length"),
    "TimingRuleEstimator": (lambda: TimingRuleEstimator(), "length"),
    "TimingRuleEstimator-engine": (lambda: TimingRuleEstimator(correction="engine", impact_snr=2.0), "length"),
    "EventDetector": (lambda: EventDetector(n_estimators=20, n_subsets=1), "events"),
    "PassSizeRegressor": (lambda: PassSizeRegressor(EventDetector(n_estimators=20, n_subsets=1), n_folds=3,
                                                    n_estimators=20), "length"),
    "CNNClassifier": (lambda: _cnn("CNNClassifier"), "fault"),
    "CNNRegressor": (lambda: _cnn("CNNRegressor"), "length"),
}


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    try:
        import torch
    except ImportError:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _window(kind: str, seed: int, duration_s: float = 0.25) -> np.ndarray:
    """Noise, or decaying 4 kHz bursts at the 6205's BPFO (with the jitter slip gives) in noise."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * FS)
    t = np.arange(n) / FS
    x = rng.normal(0.0, 1.0, n)
    if kind == "outer_race":
        rate, carrier = B6205.fault_frequencies(RPM).bpfo_hz, 4000.0
        tau = 3 / carrier
        for t0 in np.arange(rng.uniform(0, 1 / rate), duration_s, 1 / rate):
            dt = t - (t0 + rng.normal(0.0, 0.005 / rate))
            on = (dt >= 0) & (dt < 8 * tau)
            x[on] += 6.0 * np.exp(-dt[on] / tau) * np.sin(2 * np.pi * carrier * dt[on])
    return x.astype(np.float32)


def _window_events(kind: str, seed: int, duration_s: float = 0.25) -> list[dict]:
    """The bursts of :func:`_window` as events (its draws replayed): each burst's onset is both its entry and its
    exit impact (no impact delay, as below the floor)."""
    rng = np.random.default_rng(seed)
    rng.normal(0.0, 1.0, round(duration_s * FS))
    if kind != "outer_race":
        return []
    rate = B6205.fault_frequencies(RPM).bpfo_hz
    onsets = [t0 + rng.normal(0.0, 0.005 / rate) for t0 in np.arange(rng.uniform(0, 1 / rate), duration_s, 1 / rate)]
    return [{"t_entry": t, "t_exit_impact": t} for t in onsets]


def corpus_rows(n: int = 12, seed: int = 0) -> pd.DataFrame:
    """``n`` rows of the 6205 in the shard schema, healthy and outer race alternating, with their labels and
    events."""
    faults = ["healthy" if i % 2 == 0 else "outer_race" for i in range(n)]
    lengths = np.round(np.random.default_rng(seed).uniform(0.5, 2.5, n), 3)
    return pd.DataFrame([dict(sample_id=seed * 1000 + i, signal=_window(f, seed * 1000 + i), fs_hz=FS, rpm=RPM,
                              load_n=1000.0, n_balls=B6205.n_balls, ball_diameter_mm=B6205.ball_diameter_mm,
                              pitch_diameter_mm=B6205.pitch_diameter_mm, contact_angle_deg=B6205.contact_angle_deg,
                              fault=f, defect_length_mm=float(L), defect_depth_mm=0.25,
                              events=_window_events(f, seed * 1000 + i))
                         for i, (f, L) in enumerate(zip(faults, lengths, strict=True))])


def _target(X: pd.DataFrame, target):
    if target == "events":  # an object array of lists of records, as a corpus's events column
        events = np.empty(len(X), dtype=object)
        for k, (f, i) in enumerate(zip(X["fault"], X["sample_id"], strict=True)):
            events[k] = _window_events(f, int(i))
        return events
    return None if target is None else X["fault"].to_numpy() if target == "fault" else X["defect_length_mm"]


def _fit(est, X, target):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # CNNRegressor: a handful of calibration rows
        return est.fit(X, _target(X, target))


def _outputs(est, X) -> dict:
    """Every prediction-like output of a fitted estimator on ``X``, as arrays."""
    out = {}
    for m in METHODS:
        if m == "detect" or not hasattr(est, m):
            continue
        value = getattr(est, m)(X)
        if isinstance(value, pd.DataFrame) and any(pd.api.types.is_object_dtype(d) for d in value.dtypes):
            value = _padded(value)
        out[m] = value.to_numpy(float) if isinstance(value, pd.DataFrame) else np.asarray(value)
    return out


def _padded(frame: pd.DataFrame, width: int = 64) -> np.ndarray:
    """A table of lists (EventDetector's event times) as rows of fixed width, NaN-padded, one block per column."""
    out = np.full((len(frame), width * frame.shape[1]), np.nan)
    for j, column in enumerate(frame.columns):
        for i, values in enumerate(frame[column]):
            out[i, j * width:j * width + len(values)] = values
    return out


def _assert_same(a: dict, b: dict, rtol: float = 0.0, atol: float = 0.0) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if a[k].dtype.kind in "fc" and (rtol or atol):
            np.testing.assert_allclose(a[k], b[k], rtol=rtol, atol=atol, err_msg=k)
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _snapshot(X: pd.DataFrame) -> pd.DataFrame:
    return X.assign(signal=[np.array(s, copy=True) for s in X["signal"]])


def _assert_frames_equal(X: pd.DataFrame, before: pd.DataFrame) -> None:
    assert list(X.columns) == list(before.columns) and X.index.equals(before.index)
    assert (X.dtypes == before.dtypes).all()
    pd.testing.assert_frame_equal(X.drop(columns="signal"), before.drop(columns="signal"))
    for a, b in zip(X["signal"], before["signal"], strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)


@pytest.fixture(scope="module")
def data():
    return corpus_rows(12, seed=0), corpus_rows(6, seed=1)


@pytest.fixture(scope="module")
def fitted(data):
    """One fitted instance per estimator, and its outputs on the test rows (shared by the checks below)."""
    train, test = data
    out = {}

    def get(name):
        if name not in out:
            make, target = ESTIMATORS[name]
            est = _fit(make(), train, target)
            out[name] = (est, _outputs(est, test))
        return out[name]

    return get


NAMES = list(ESTIMATORS)


# --- scikit-learn's checks that need no data ---------------------------------------------------------------------

@pytest.mark.parametrize("check", [ec.check_parameters_default_constructible, ec.check_no_attributes_set_in_init,
                                   ec.check_get_params_invariance, ec.check_set_params, ec.check_estimator_repr,
                                   ec.check_estimator_cloneable, ec.check_mixin_order,
                                   ec.check_do_not_raise_errors_in_init_or_set_params],
                         ids=lambda c: c.__name__)
@pytest.mark.parametrize("name", NAMES)
def test_sklearn_check(name, check):
    est = ESTIMATORS[name][0]()
    check(type(est).__name__, est)
    if "-" not in name:  # the defaults too
        check(type(est).__name__, type(est)())


# --- restated on corpus rows -------------------------------------------------------------------------------------

def _unfitted_cases():
    cases = []
    for name, (make, _) in ESTIMATORS.items():
        try:
            est = make()
        except pytest.skip.Exception:
            cases.append(pytest.param(name, "predict", marks=pytest.mark.skip(reason="torch not installed")))
            continue
        cases += [pytest.param(name, m) for m in METHODS if hasattr(est, m)]
    return cases


@pytest.mark.parametrize(("name", "method"), _unfitted_cases())
def test_unfitted_estimator_raises_not_fitted_error(name, method, data):
    # sklearn's check_estimators_unfitted (for every method that needs the fit) and check_fit_check_is_fitted
    est = ESTIMATORS[name][0]()
    _, test = data
    with pytest.raises(NotFittedError):
        getattr(est, method)(test)
    with pytest.raises(NotFittedError):
        check_is_fitted(est)


@pytest.mark.parametrize("name", NAMES)
def test_fit_returns_self_and_leaves_params_and_inputs_alone(name, data):
    # check_estimators_fit_returns_self, check_estimators_overwrite_params, check_dont_overwrite_parameters,
    # check_dict_unchanged, check_sample_weights_not_overwritten (the labels), on read-only signals
    # (check_readonly_memmap_input: Arrow hands out read-only arrays)
    make, target = ESTIMATORS[name]
    train, test = (X.assign(signal=[np.array(s) for s in X["signal"]]) for X in data)
    for X in (train, test):
        for s in X["signal"]:
            s.setflags(write=False)
    train_before, test_before = _snapshot(train), _snapshot(test)
    y = _target(train, target)
    y_before = None if y is None else copy.deepcopy(y)
    est = make()
    params = copy.deepcopy(est.get_params())
    public = {k for k in vars(est) if not k.startswith("_")}
    assert _fit(est, train, target) is est
    check_is_fitted(est)
    new = {k for k in vars(est) if not k.startswith("_")} - public
    assert all(k.endswith("_") for k in new), f"fit set public attributes without a trailing _: {new}"
    after = est.get_params()
    assert after.keys() == params.keys()
    for k, v in params.items():
        assert repr(after[k]) == repr(v), f"fit changed parameter {k}: {v!r} -> {after[k]!r}"
    state = copy.deepcopy({k: v for k, v in vars(est).items() if k != "net_"})
    outputs = _outputs(est, test)
    assert outputs
    assert set(vars(est)) == set(state) | ({"net_"} if "net_" in vars(est) else set())
    for k, v in state.items():
        assert repr(vars(est)[k]) == repr(v), f"predicting changed {k}"
    _assert_frames_equal(train, train_before)
    _assert_frames_equal(test, test_before)
    if y is not None:
        np.testing.assert_array_equal(np.asarray(y), np.asarray(y_before))


@pytest.mark.parametrize("name", NAMES)
def test_fitting_twice_gives_the_same_predictions(name, data, fitted):
    # check_fit_idempotent: a refit, a fresh clone fitted, and one fitted on the same rows under another index
    # (a split taken out of a corpus keeps the corpus' index) all predict as the first fit did
    train, test = data
    est, first = fitted(name)
    est = copy.deepcopy(est)
    target = ESTIMATORS[name][1]
    _assert_same(_outputs(_fit(est, train, target), test), first)
    _assert_same(_outputs(_fit(clone(est), train, target), test), first)
    moved = train.set_index(pd.Index(50 + 3 * np.arange(len(train))))
    _assert_same(_outputs(_fit(clone(est), moved, target), test), first)


@pytest.mark.parametrize("name", NAMES)
def test_clone_is_an_unfitted_equal(name, data, fitted):
    # check_estimator_cloneable goes further: the clone of a fitted estimator has its parameters, no fitted state
    est, _ = fitted(name)
    twin = clone(est)
    assert twin is not est and type(twin) is type(est)
    assert repr(twin.get_params()) == repr(est.get_params())
    assert not any(k.endswith("_") and not k.startswith("_") for k in vars(twin))
    with pytest.raises(NotFittedError):
        check_is_fitted(twin)


@pytest.mark.parametrize("name", NAMES)
def test_pickle_round_trip(name, data, fitted):
    # check_estimators_pickle
    _, test = data
    est, first = fitted(name)
    back = pickle.loads(pickle.dumps(est))
    assert type(back) is type(est) and repr(back.get_params()) == repr(est.get_params())
    _assert_same(_outputs(back, test), first)


@pytest.mark.parametrize("name", NAMES)
def test_predictions_do_not_depend_on_the_index_order_or_company_of_the_rows(name, data, fitted):
    # check_methods_sample_order_invariance and check_methods_subset_invariance, plus a DataFrame's index
    _, test = data
    est, first = fitted(name)
    # batched float32 convolutions, and BLAS on a different number of rows, may round differently
    tol = (1e-5, 1e-6) if name.startswith("CNN") else (1e-12, 1e-15)
    order = np.array([3, 0, 5, 1, 4, 2])
    shuffled = test.iloc[order].set_index(pd.Index(100 + 7 * np.arange(len(test))))
    _assert_same(_outputs(est, shuffled), {k: v[order] for k, v in first.items()}, *tol)
    one_by_one = [_outputs(est, test.iloc[[i]]) for i in range(len(test))]
    _assert_same({k: np.concatenate([o[k] for o in one_by_one]) for k in first}, first, *tol)


@pytest.mark.parametrize("name", NAMES)
def test_the_estimator_is_exported_by_spallsim_models(name):
    import spallsim.models

    cls = type(ESTIMATORS[name][0]())
    assert getattr(spallsim.models, cls.__name__) is cls and cls.__name__ in spallsim.models.__all__
