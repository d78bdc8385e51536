"""1-D CNN baselines on corpus rows (torch, CPU): :class:`CNNClassifier` (fault type), :class:`CNNRegressor` (length).

Both are scikit-learn estimators whose X is a DataFrame of corpus rows (the shard schema). A row becomes a fixed
vector by :class:`Preprocessing`, the same function whether the model is fitted in memory (:meth:`fit`) or from
a corpus' Parquet shards (:meth:`fit_corpus`):

- ``envelope``: the log squared envelope spectrum (kurtogram band) on a fixed grid of shaft orders, so that
  windows at different speeds and sampling rates pool and a model trained at some speeds applies at others;
- ``raw``: the window itself, resampled to the model's rate and standardised.

Fitted models are saved as JSON configuration plus float32 weights (:meth:`to_state` / :meth:`from_state`); no
pickle is involved.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Self

import numpy as np
import numpy.typing as npt
import pandas as pd
import pyarrow.parquet as pq
import torch
from scipy.ndimage import median_filter
from scipy.signal import resample_poly
from sklearn.base import BaseEstimator, ClassifierMixin, RegressorMixin
from sklearn.model_selection import train_test_split
from sklearn.utils.validation import check_is_fitted
from torch import nn
from tqdm.auto import tqdm

from spallsim._validate import check_choice, check_positive, check_range
from spallsim.models import augment as _augment
from spallsim.models.domain import check_rows
from spallsim.models.spectra import order_spectrum

if TYPE_CHECKING:
    from spallsim.datasets.torch_windows import TorchWindows

REPRESENTATIONS = ("envelope", "raw")
#: Columns of a corpus row each representation reads.
ROW_COLUMNS = {"envelope": ("signal", "fs_hz", "rpm"), "raw": ("signal", "fs_hz")}
_RATIO_DENOMINATOR = 1000  # rate ratios as integer fractions for resample_poly (48000 / 25600 = 15 / 8)
_LOG_FLOOR = 1e-3  # SES bins 30 dB under the row's median carry no line: clipping keeps log10 finite
#: Lower edge of the logarithmic order grid [shaft orders]: below the cage order of common ball bearings
#: (f_c / f_r = (1 - d cos(alpha) / D) / 2, ~0.38-0.42), the lowest fault line.
LOG_MIN_ORDER = 0.25
_RAW_STEM_WIDTH = 64  # a wide first kernel on raw windows (WDCNN, Zhang et al. 2017): 1.3 ms at 48 kHz
_POOL = {"envelope": 2, "raw": 4}
_PREDICT_BATCH = 256
#: Labels to (targets, boolean mask of the rows that train): an estimator's ``_encode`` or ``_encode_streamed``.
_Encoder = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


# --------------------------------------------------------------------------------------------------------------
# Preprocessing
# --------------------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Preprocessing:
    """The map from corpus rows to network inputs, and its fitted constants.

    Parameters
    ----------
    representation : str
        ``envelope`` or ``raw``.
    fs_hz : float
        The model's sampling rate [Hz]; every window is resampled to it first.
    n_samples : int
        Window length the model uses, at ``fs_hz`` [samples]: longer windows are cut to their first
        ``n_samples``, shorter ones refused.
    max_order, order_resolution : float
        The envelope grid ``order_resolution, 2 order_resolution, ..., max_order`` [shaft orders].
    background_orders : float
        Width of the running median that each envelope bin is divided by [shaft orders]; 0: the row's median.
    log_step : float
        Width of the cells of a logarithmic order grid, ln(upper / lower edge) [-], from :data:`LOG_MIN_ORDER` to
        ``max_order``: each cell takes the largest value of the linear grid within it. 0: the linear grid itself
        (models saved before this option).
    offset, scale : float
        Fitted normalisation: inputs are (feature - offset) / scale.
    """

    representation: str
    fs_hz: float
    n_samples: int
    max_order: float = 20.0
    order_resolution: float = 0.05
    background_orders: float = 0.0  # models saved before it existed divided by the row's median
    log_step: float = 0.0  # and these took the linear grid
    offset: float = 0.0
    scale: float = 1.0

    @property
    def linear_orders(self) -> np.ndarray:
        """The linear order grid [shaft orders] the envelope is first sampled on (order 0, the removed mean, left
        out)."""
        return np.arange(0.0, self.max_order + self.order_resolution / 2, self.order_resolution)[1:]

    @property
    def log_edges(self) -> np.ndarray:
        """Edges of the logarithmic grid's cells [shaft orders] (``log_step`` > 0)."""
        return np.exp(np.arange(np.log(LOG_MIN_ORDER), np.log(self.max_order) + self.log_step, self.log_step))

    @property
    def orders(self) -> np.ndarray:
        """The envelope representation's order grid [shaft orders]: the linear grid, or the centres of the
        logarithmic grid's cells."""
        if self.log_step == 0:
            return self.linear_orders
        edges = self.log_edges
        return np.sqrt(edges[:-1] * edges[1:])

    @property
    def n_inputs(self) -> int:
        """Length of one network input."""
        return self.orders.size if self.representation == "envelope" else self.n_samples

    def features(self, signals: Sequence[npt.ArrayLike] | np.ndarray, fs_hz: npt.ArrayLike,
                 rpm: npt.ArrayLike | None = None) -> np.ndarray:
        """Unnormalised inputs [rows, n_inputs] (float32) of windows ``signals`` at ``fs_hz`` [Hz], ``rpm``."""
        fs_hz = np.broadcast_to(np.asarray(fs_hz, dtype=float), (len(signals),))
        rpm = np.broadcast_to(np.asarray(np.nan if rpm is None else rpm, dtype=float), (len(signals),))
        rows = [self._row(i, x, f, r) for i, (x, f, r) in enumerate(zip(signals, fs_hz, rpm, strict=True))]
        return np.vstack(rows).astype(np.float32) if rows else np.empty((0, self.n_inputs), np.float32)

    def transform(self, signals: Sequence[npt.ArrayLike] | np.ndarray, fs_hz: npt.ArrayLike,
                  rpm: npt.ArrayLike | None = None) -> np.ndarray:
        """Network inputs [rows, n_inputs] (float32): :meth:`features`, normalised."""
        return self.normalise(self.features(signals, fs_hz, rpm))

    def normalise(self, features: np.ndarray) -> np.ndarray:
        """(features - offset) / scale, float32."""
        return ((features - self.offset) / self.scale).astype(np.float32)

    def fitted(self, features: np.ndarray) -> Preprocessing:
        """A copy whose normalisation is fitted on ``features`` (the envelope's; raw windows are standardised
        one by one already)."""
        if self.representation == "raw":
            return self
        return dataclasses.replace(self, offset=float(features.mean()), scale=float(features.std()) or 1.0)

    def _row(self, i: int, x: npt.ArrayLike, fs_row: float, rpm: float) -> np.ndarray:
        x = self._window(i, x, fs_row)
        if self.representation == "raw":
            mean, std = x.mean(dtype=np.float64), x.std(dtype=np.float64)
            return (x - np.float32(mean)) / np.float32(std if std > 0 else 1.0)
        _, s = order_spectrum(x, self.fs_hz, check_positive("rpm", float(rpm)), max_order=self.max_order,
                              resolution=self.order_resolution)
        s = s[1:]
        # relative to the row's own background: the gain of a sensor (synthetic vs real) drops out, and with a
        # running median also the slope that the sensor's resonances and the noise colour give the spectrum,
        # so that only lines stand out
        if self.background_orders > 0:
            cells = 2 * int(round(0.5 * self.background_orders / self.order_resolution)) + 1
            background = median_filter(s, size=max(cells, 3), mode="nearest")
        else:
            background = np.full_like(s, np.median(s))
        lines = np.log10(np.maximum(np.divide(s, background, out=s.copy(), where=background > 0), _LOG_FLOOR))
        return lines if self.log_step == 0 else self._log_cells(lines)

    def _log_cells(self, lines: np.ndarray) -> np.ndarray:
        # The cage slips 0.5-3 % against the kinematics and every harmonic of a fault line moves by the same
        # factor: on a log grid that is one shift for the whole comb, which convolutions see as the same pattern
        # (as they see the combs of the fault families, k f_fault, apart from where they start). It also gives the
        # orders below 10, where the cage, shaft and fault fundamentals and their sidebands lie, most of the cells:
        # on CWRU that mattered as much (README, "Sim-to-real").
        linear, edges = self.linear_orders, self.log_edges
        cell = np.searchsorted(edges, linear, side="right") - 1
        inside = (cell >= 0) & (cell < edges.size - 1)
        out = np.full(edges.size - 1, -np.inf)
        np.maximum.at(out, cell[inside], lines[inside])
        empty = ~np.isfinite(out)  # cells narrower than the linear grid's spacing, at low orders
        out[empty] = np.interp(self.orders[empty], linear, lines)
        return out

    def _window(self, i: int, signal: npt.ArrayLike, fs_row: float) -> np.ndarray:
        x = np.asarray(signal, dtype=np.float32)  # the corpus' precision; float64 would double the cost of raw epochs
        fs_row = check_positive("fs_hz", float(fs_row))
        if x.ndim != 1:
            raise ValueError(f"signal of row {i} has shape {x.shape}; it must be 1-D")
        up, down = _ratio(self.fs_hz, fs_row)
        n = _resampled_length(x.size, up, down)
        if n < self.n_samples:
            raise ValueError(f"signal of row {i} has {x.size} samples at fs_hz={fs_row:g} ({n} at the model's "
                             f"{self.fs_hz:g} Hz); valid range is >= {self.n_samples} samples at "
                             f"{self.fs_hz:g} Hz ({self.n_samples / self.fs_hz:g} s)")
        if (up, down) != (1, 1):
            x = resample_poly(x, up, down).astype(np.float32)
        return x[:self.n_samples]


def _ratio(fs_model: float, fs_row: float) -> tuple[int, int]:
    r = Fraction(fs_model / fs_row).limit_denominator(_RATIO_DENOMINATOR)
    return r.numerator, r.denominator


def _resampled_length(n: int, up: int, down: int) -> int:
    return -(-n * up // down)  # resample_poly's output length, ceil(n up / down)


def _input_spec(fs_rows: npt.ArrayLike, lengths: Iterable[int], fs_hz: float | None) -> tuple[float, int]:
    """(model rate [Hz], window length [samples]): the given rate or the lowest training rate, and the shortest
    training window at it."""
    fs_rows = np.asarray(fs_rows, dtype=float)
    for f in np.unique(fs_rows):
        check_positive("fs_hz", float(f))
    fs = float(fs_rows.min()) if fs_hz is None else check_positive("fs_hz", fs_hz)
    n = min(_resampled_length(int(m), *_ratio(fs, f)) for f, m in zip(fs_rows, lengths, strict=True))
    return fs, int(n)


def _check_frame(X: pd.DataFrame, representation: str) -> pd.DataFrame:
    return check_rows(X, ROW_COLUMNS[representation], f"representation={representation!r}")


def _row_args(X: pd.DataFrame, representation: str) -> tuple[list[np.ndarray], np.ndarray, np.ndarray | None]:
    rpm = X["rpm"].to_numpy(float) if representation == "envelope" else None
    return list(X["signal"]), X["fs_hz"].to_numpy(float), rpm


# --------------------------------------------------------------------------------------------------------------
# Network
# --------------------------------------------------------------------------------------------------------------

class _Net(nn.Module):
    """Conv-BN-ReLU-max-pool blocks and a linear head.

    On the envelope grid a line's order is what tells faults apart, so the head sees every position
    (flattened); on raw windows an impact may fall anywhere, so the head sees the global maximum of each channel.
    """

    def __init__(self, representation: str, n_inputs: int, channels: Sequence[int], kernel_size: int,
                 raw_stride: int, dropout: float, n_out: int) -> None:
        super().__init__()
        blocks, c_in = [], 1
        for k, c in enumerate(channels):
            width, stride = (_RAW_STEM_WIDTH, raw_stride) if representation == "raw" and k == 0 else (kernel_size, 1)
            blocks += [nn.Conv1d(c_in, c, width, stride=stride, padding=width // 2), nn.BatchNorm1d(c), nn.ReLU(),
                       nn.MaxPool1d(_POOL[representation])]
            c_in = c
        if representation == "raw":
            blocks.append(nn.AdaptiveMaxPool1d(1))
        self.body = nn.Sequential(*blocks, nn.Flatten())
        with torch.no_grad():
            n_flat = self.body(torch.zeros(1, 1, n_inputs)).shape[1]
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(n_flat, n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x.unsqueeze(1)))


def _net_outputs(net: nn.Module, inputs: np.ndarray) -> np.ndarray:
    net.eval()
    with torch.no_grad():
        out = [net(torch.from_numpy(inputs[i:i + _PREDICT_BATCH])) for i in range(0, len(inputs), _PREDICT_BATCH)]
    return torch.cat(out).numpy() if out else np.empty((0, net.head[-1].out_features), np.float32)


# --------------------------------------------------------------------------------------------------------------
# Training batches
# --------------------------------------------------------------------------------------------------------------

class _MemoryBatches:
    """Epochs over inputs held in memory, in an order drawn from a seeded generator."""

    def __init__(self, inputs: np.ndarray, targets: np.ndarray, batch_size: int, seed: int) -> None:
        self.inputs, self.targets, self.batch_size = torch.from_numpy(inputs), torch.from_numpy(targets), batch_size
        self.generator = torch.Generator().manual_seed(seed)

    def epoch(self, epoch: int) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        order = torch.randperm(len(self.targets), generator=self.generator)
        for i in range(0, len(order), self.batch_size):
            idx = order[i:i + self.batch_size]
            yield self.inputs[idx], self.targets[idx]


class _StreamBatches:
    """Epochs streamed from a corpus split through :class:`TorchWindows`, preprocessed batch by batch (with the
    augmented copies of each window where ``augment`` holds :func:`spallsim.models.augment.settings`)."""

    def __init__(self, windows: TorchWindows, prep: Preprocessing, encode: _Encoder,
                 augment: dict | None = None) -> None:
        self.windows, self.prep, self.encode, self.augment = windows, prep, encode, augment

    def epoch(self, epoch: int) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        self.windows.set_epoch(epoch)
        for X, y, extra in self.windows:
            inputs, targets = _preprocess_batch(self.prep, X, y, extra, self.encode, augment=self.augment)
            if len(targets):
                yield torch.from_numpy(inputs), torch.from_numpy(targets)


def _preprocess_batch(prep: Preprocessing, X: Any, y: Any, extra: dict, encode: _Encoder, *, normalise: bool = True,
                      augment: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inputs and targets of a streamed batch; with ``augment`` (settings), followed by the augmented copies of
    its windows, seeded by their ``sample_id``."""
    targets, keep = encode(np.asarray(y))
    X, fs = np.asarray(X)[keep], np.asarray(extra["fs_hz"])[keep]
    rpm = np.asarray(extra["rpm"])[keep] if "rpm" in extra else None
    if augment is not None:
        reps = 1 + augment["copies"]
        X = [*X, *_augment.copy_signals(X, fs, np.asarray(extra["sample_id"])[keep], augment)]
        fs, targets, rpm = np.tile(fs, reps), np.tile(targets, reps), None if rpm is None else np.tile(rpm, reps)
    feats = prep.features(X, fs, rpm)
    return (prep.normalise(feats) if normalise else feats), targets


def _collect(windows: TorchWindows, prep: Preprocessing, encode: _Encoder, *, normalise: bool = True,
             augment: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Features and targets of every row of a streamed split, in memory (small: the validation split, or the
    envelope representation's few hundred floats per row), with augmented copies where ``augment`` says."""
    parts = [_preprocess_batch(prep, X, y, extra, encode, normalise=normalise, augment=augment)
             for X, y, extra in windows]
    if not parts:
        return np.empty((0, prep.n_inputs), np.float32), encode(np.empty(0))[0]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


# --------------------------------------------------------------------------------------------------------------
# Estimators
# --------------------------------------------------------------------------------------------------------------

class _CNNBase(BaseEstimator):
    """Fitting, prediction and state shared by the two estimators; subclasses set the targets and the loss."""

    _default_label: str

    # --- subclass hooks -------------------------------------------------------------------------------------------
    def _start(self, y: np.ndarray | None = None, classes: Sequence[str] | None = None) -> None:
        """Fitted label state (classes) from the labels ``y`` or a streamed split's ``classes``."""
        raise NotImplementedError

    def _encode(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(targets, boolean mask of the rows that train) of labels ``y``."""
        raise NotImplementedError

    def _encode_streamed(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_encode` of the targets :class:`TorchWindows` yields."""
        return self._encode(y)

    def _n_outputs(self) -> int:
        raise NotImplementedError

    def _loss(self, out: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def _finish(self, val_inputs: np.ndarray, val_targets: np.ndarray) -> None:
        """Fitted state that needs the trained network and the validation rows."""

    def _split(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    # --- fitting --------------------------------------------------------------------------------------------------
    def fit(self, X: pd.DataFrame, y: npt.ArrayLike) -> Self:
        """Fit on corpus rows ``X`` (a DataFrame in the shard schema) and labels ``y``; returns self.

        ``validation_fraction`` of the rows is held out for early stopping (and, for the regressor, the
        conformal calibration of the interval).
        """
        self._check_params()
        settings = self._augment_settings()
        X = _check_frame(X, self.representation)
        y = np.asarray(y)
        self._start(y=y)
        targets, keep = self._encode(y)
        if not keep.any():
            raise ValueError(f"y has no usable label among its {len(y)} rows (healthy rows have no length)")
        X = X[keep]
        fs, n = _input_spec(X["fs_hz"], [_augment.copy_length(len(s), settings) for s in X["signal"]], self.fs_hz)
        prep = self._preprocessing(fs, n)
        feats = prep.features(*_row_args(X, self.representation))
        train, val = self._split(targets)
        feats_train, targets_train = feats[train], targets[train]
        if settings is not None:  # copies of the training rows only: the validation rows stay as generated
            copies = _augment.copy_rows(X.iloc[train], settings, _augment.row_keys(X)[train])
            feats_train = np.concatenate([feats_train, prep.features(*_row_args(copies, self.representation))])
            targets_train = np.tile(targets_train, 1 + settings["copies"])
        prep = prep.fitted(feats_train)
        batches = _MemoryBatches(prep.normalise(feats_train), targets_train, self.batch_size, self.random_state)
        return self._train(prep, batches, prep.normalise(feats[val]), targets[val])

    def fit_corpus(self, corpus_dir: str | os.PathLike[str], train_split: str = "train",
                   validation_split: str = "validation", label: str | None = None) -> Self:
        """Fit on a generated corpus, streamed from its Parquet shards; returns self.

        Parameters
        ----------
        corpus_dir : str or os.PathLike
            A folder written by ``spallsim generate``.
        train_split, validation_split : str
            Splits to train on and to stop early (and calibrate the interval) on.
        label : str, optional
            Label column; default ``fault`` (classifier) or ``defect_length_mm`` (regressor).

        Notes
        -----
        Training windows are read a batch at a time. Envelope inputs (a few hundred floats per row, ~1 % of a
        1 s window) are computed in one pass and kept, since the kurtogram costs ~10 ms a row; raw windows are
        re-read and re-preprocessed every epoch, so memory stays at a batch. The validation split is held in
        memory after preprocessing.
        """
        from spallsim.datasets.torch_windows import TorchWindows

        self._check_params()
        settings = self._augment_settings()
        label = self._default_label if label is None else label
        columns = [c for c in ROW_COLUMNS[self.representation] if c != "signal"] + ["sample_id"] * bool(settings)
        # kept envelope inputs are shuffled in memory; streamed raw windows by TorchWindows, epoch by epoch
        streamed = self.representation == "raw"
        train = TorchWindows(corpus_dir, train_split, label=label, batch_size=self.batch_size, shuffle=streamed,
                             seed=self.random_state, columns=columns)
        self._start(classes=train.classes)
        val = TorchWindows(corpus_dir, validation_split, label=label, batch_size=_PREDICT_BATCH,
                           classes=train.classes, columns=columns)
        prep = self._preprocessing(*_corpus_input_spec(train.files, self.fs_hz, settings))
        if not streamed:
            feats, targets = _collect(train, prep, self._encode_streamed, normalise=False, augment=settings)
            prep = prep.fitted(feats)
            batches: _MemoryBatches | _StreamBatches = _MemoryBatches(prep.normalise(feats), targets, self.batch_size,
                                                                      self.random_state)
        else:
            batches = _StreamBatches(train, prep, self._encode_streamed, settings)
        return self._train(prep, batches, *_collect(val, prep, self._encode_streamed))

    def _train(self, prep: Preprocessing, batches: _MemoryBatches | _StreamBatches, val_inputs: np.ndarray,
               val_targets: np.ndarray) -> Self:
        if len(val_targets) == 0:
            raise ValueError("the validation rows are empty; early stopping needs at least one")
        self.preprocessing_ = prep
        self.input_spec_ = dict(fs_hz=prep.fs_hz, n_samples=prep.n_samples, representation=prep.representation)
        self.architecture_: dict[str, Any] = dict(
            representation=prep.representation, n_inputs=prep.n_inputs, channels=[int(c) for c in self.channels],
            kernel_size=int(self.kernel_size), raw_stride=int(self.raw_stride), dropout=float(self.dropout),
            n_out=self._n_outputs())
        val_t = torch.from_numpy(val_targets)
        with torch.random.fork_rng(devices=[]):  # seeds dropout and the weights without touching the caller's RNG
            torch.manual_seed(self.random_state)
            net = _Net(**self.architecture_)
            opt = torch.optim.Adam(net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)
            self.history_: dict[str, list[float]] = {"train_loss": [], "val_loss": []}
            best_loss, best_state, self.best_epoch_ = math.inf, None, 0
            epochs = tqdm(range(int(self.max_epochs)), desc=type(self).__name__, unit="epoch",
                          disable=not self.progress)
            for epoch in epochs:
                train_loss = self._train_epoch(net, opt, batches.epoch(epoch))
                with torch.no_grad():
                    val_loss = float(self._loss(torch.from_numpy(_net_outputs(net, val_inputs)), val_t))
                if not math.isfinite(val_loss):
                    raise ValueError(f"validation loss is {val_loss} at epoch {epoch}: training diverged; lower "
                                     f"learning_rate={self.learning_rate!r}")
                self.history_["train_loss"].append(train_loss)
                self.history_["val_loss"].append(val_loss)
                epochs.set_postfix(train=f"{train_loss:.4f}", val=f"{val_loss:.4f}")
                if val_loss < best_loss:
                    best_loss, best_state, self.best_epoch_ = val_loss, copy.deepcopy(net.state_dict()), epoch
                elif epoch - self.best_epoch_ >= self.patience:
                    break
        net.load_state_dict(best_state)
        self.net_ = net.eval()
        self._finish(val_inputs, val_targets)
        return self

    def _train_epoch(self, net: nn.Module, opt: torch.optim.Optimizer,
                     batches: Iterable[tuple[torch.Tensor, torch.Tensor]]) -> float:
        net.train()
        total, n = 0.0, 0
        for x, t in batches:
            opt.zero_grad()
            loss = self._loss(net(x), t)
            loss.backward()
            opt.step()
            total, n = total + loss.item() * len(t), n + len(t)
        if n == 0:
            raise ValueError("the training rows are empty")
        return total / n

    def _preprocessing(self, fs_hz: float, n_samples: int) -> Preprocessing:
        return Preprocessing(self.representation, fs_hz, n_samples, float(self.max_order),
                             float(self.order_resolution), float(self.background_orders), float(self.log_step))

    def _check_params(self) -> None:
        check_choice("representation", self.representation, REPRESENTATIONS)
        check_range("validation_fraction", self.validation_fraction, 0.0, 1.0)
        check_range("dropout", self.dropout, 0.0, 1.0, low_open=False)
        for name in ("learning_rate", "max_order", "order_resolution", "batch_size", "max_epochs", "kernel_size",
                     "raw_stride"):
            check_positive(name, getattr(self, name))
        check_range("background_orders", self.background_orders, 0.0, float(self.max_order), low_open=False,
                    high_open=False)
        check_range("log_step", self.log_step, 0.0, 0.1, low_open=False, high_open=False)
        if self.representation == "envelope" and self.log_step > 0 and self.max_order <= 2 * LOG_MIN_ORDER:
            raise ValueError(f"max_order={self.max_order!r} is out of range for log_step={self.log_step!r}; valid "
                             f"range is > {2 * LOG_MIN_ORDER:g} (the logarithmic grid starts at {LOG_MIN_ORDER:g})")
        check_range("weight_decay", self.weight_decay, 0.0, low_open=False)
        check_range("patience", self.patience, 0.0, low_open=False)
        if not self.channels:
            raise ValueError("channels=() is empty; give at least one convolution block's width")
        self._augment_settings()

    def _augment_settings(self) -> dict | None:
        """The checked :func:`spallsim.models.augment.settings` of ``augment`` (None: off, and for a regressor)."""
        return _augment.settings(getattr(self, "augment", False))

    # --- prediction -----------------------------------------------------------------------------------------------
    def _outputs(self, X: pd.DataFrame) -> np.ndarray:
        """The network's outputs [rows, n_out] for corpus rows ``X``."""
        check_is_fitted(self, "net_")
        X = _check_frame(X, self.representation)
        return _net_outputs(self.net_, self.preprocessing_.transform(*_row_args(X, self.representation)))

    # --- state ----------------------------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The fitted estimator as (JSON-serialisable configuration, float32 weights by name).

        :meth:`from_state` rebuilds it; ``spallsim.models.save`` writes the two as JSON and safetensors.
        """
        check_is_fitted(self, "net_")
        params = self.get_params(deep=False)
        params["channels"] = [int(c) for c in params["channels"]]
        config = {"class": type(self).__name__, "params": params, "input_spec": self.input_spec_,
                  "preprocessing": dataclasses.asdict(self.preprocessing_), "architecture": self.architecture_,
                  "history": self.history_, "best_epoch": int(self.best_epoch_), **self._label_state()}
        arrays = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in self.net_.state_dict().items()}
        return config, arrays

    @classmethod
    def from_state(cls, config: dict, arrays: dict[str, np.ndarray]) -> Self:
        """The fitted estimator that :meth:`to_state` described."""
        if config.get("class") != cls.__name__:
            raise ValueError(f"config class={config.get('class')!r} is not {cls.__name__!r}")
        # saved before these options: the window's median, the linear grid
        params = {"background_orders": 0.0, "log_step": 0.0, **config["params"]}
        est = cls(**{**params, "channels": tuple(params["channels"])})
        est.preprocessing_ = Preprocessing(**config["preprocessing"])
        est.input_spec_ = dict(config["input_spec"])
        est.architecture_ = dict(config["architecture"])
        est.history_ = {k: list(v) for k, v in config["history"].items()}
        est.best_epoch_ = int(config["best_epoch"])
        est._set_label_state(config)
        net = _Net(**est.architecture_)
        net.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in arrays.items()})
        est.net_ = net.eval()
        return est

    def _label_state(self) -> dict:
        raise NotImplementedError

    def _set_label_state(self, config: dict) -> None:
        raise NotImplementedError


def _corpus_input_spec(files: Iterable[str | os.PathLike[str]], fs_hz: float | None,
                       augment: dict | None = None) -> tuple[float, int]:
    """:func:`_input_spec` of a corpus split, from its rates and its shards' window lengths (no signal read), or
    of the augmented copies of its windows (``augment``: settings), which may be shorter."""
    fs_rows, lengths = [], []
    for f in files:
        rates = pq.read_table(f, columns=["fs_hz"]).column("fs_hz").to_numpy()
        fs_rows.append(rates)
        n = _augment.copy_length(pq.read_schema(f).field("signal").type.list_size, augment)
        lengths.append(np.full(rates.size, n))
    return _input_spec(np.concatenate(fs_rows), np.concatenate(lengths), fs_hz)


_COMMON_PARAMS_DOC = """representation : str
        ``envelope`` (log squared envelope spectrum on a grid of shaft orders; needs ``rpm``) or ``raw`` (the
        window resampled to ``fs_hz`` and standardised).
    fs_hz : float, optional
        The model's sampling rate [Hz]; None: the lowest training rate. Rows at other rates are resampled.
    max_order, order_resolution : float
        Envelope grid: ``order_resolution, ..., max_order`` [shaft orders]. 20 orders hold three harmonics of
        BPFO and BPFI of common bearings; 0.05 is finer than the SES bins of a 1 s window at 900 rpm (0.067).
    background_orders : float
        Each envelope bin is divided by the running median over this many orders around it [shaft orders]: what
        the network sees are lines over their local background, not the spectrum's slope, which the rig's
        resonances and noise colour set (0: the window's median; models saved before this option divide by it).
    log_step : float
        Cell width of a logarithmic order grid, ln(upper / lower edge) [-], from 0.25 orders to ``max_order``,
        each cell the largest value of the linear grid in it; 0: the linear grid. On it a slip or a wrong speed
        shifts a fault's whole comb of harmonics by one amount, so the convolutions meet the same pattern at
        every slip (0.005: 0.5 % cells, a sixth of the cage slip's range).
    channels : tuple of int
        Output channels of each convolution block (each halves the envelope grid / quarters a raw window).
    kernel_size : int
        Width of the convolutions after a raw window's wide first one [inputs].
    raw_stride : int
        Stride of a raw window's first convolution (64 samples wide) [samples]. 16 trains ~3x faster than 8;
        8 was the more accurate on held-out lengths in one trial (see :class:`CNNRegressor`).
    dropout : float
        Dropout before the linear head.
    learning_rate, weight_decay : float
        Adam's step size and L2 weight decay.
    batch_size, max_epochs, patience : int
        Windows per step; most epochs; epochs without a better validation loss before stopping (the best
        epoch's weights are kept).
    validation_fraction : float
        Share of the rows :meth:`fit` holds out for early stopping (``fit_corpus`` uses a split instead).
    random_state : int
        Seed of the weights, dropout, the hold-out and the batch order: equal seeds give equal models.
    progress : bool
        Show a progress bar over epochs (tqdm)."""


class CNNClassifier(ClassifierMixin, _CNNBase):
    """Fault type (``healthy``, ``outer_race``, ...) of corpus rows from a small 1-D CNN.

    Parameters
    ----------
    {common}

    Attributes
    ----------
    classes_ : numpy.ndarray
        Class labels, in the order of :meth:`predict_proba`'s columns.
    input_spec_ : dict
        ``fs_hz`` [Hz], ``n_samples`` (window length at fs_hz) and ``representation`` the model expects.
    preprocessing_ : Preprocessing
        The fitted row-to-input map.
    history_ : dict
        ``train_loss`` and ``val_loss`` (cross-entropy [nats]) per epoch.
    best_epoch_ : int
        Index into ``history_`` of the epoch whose weights were kept.

    augment : bool or dict
        Training-time augmentation that a real sensor would explain (:mod:`spallsim.models.augment`: a random
        gain, band-limited noise, a time stretch within the cage-slip range and a random band-pass, applied to
        ``copies`` copies of every training window, seeded per window): False (default) off, True its defaults,
        a dict some settings (:func:`spallsim.models.augment.settings`). Validation rows are never augmented.

    Notes
    -----
    The default ``envelope`` representation puts an outer-race fault where the kinematics says it is (a line
    at BPFO, in orders), whatever the speed, the sampling rate or the sensor's gain; the network then only has
    to learn which lines matter, which a few dozen windows suffice for.
    """

    _default_label = "fault"

    def __init__(self, representation: str = "envelope", fs_hz: float | None = None, max_order: float = 20.0,
                 order_resolution: float = 0.05, background_orders: float = 1.0, log_step: float = 0.005,
                 channels: Sequence[int] = (16, 32, 32), kernel_size: int = 7, raw_stride: int = 16,
                 dropout: float = 0.5, learning_rate: float = 1e-3, weight_decay: float = 1e-2, batch_size: int = 32,
                 max_epochs: int = 100, patience: int = 10, validation_fraction: float = 0.2, random_state: int = 0,
                 progress: bool = False, augment: bool | dict = False) -> None:
        self.representation = representation
        self.fs_hz = fs_hz
        self.max_order = max_order
        self.order_resolution = order_resolution
        self.background_orders = background_orders
        self.log_step = log_step
        self.channels = channels
        self.kernel_size = kernel_size
        self.raw_stride = raw_stride
        self.dropout = dropout
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.random_state = random_state
        self.progress = progress
        self.augment = augment

    def predict_proba(self, X: pd.DataFrame) -> np.ndarray:
        """Class probabilities [rows, classes], columns in ``classes_`` order."""
        return torch.softmax(torch.from_numpy(self._outputs(X)), dim=1).numpy()

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """Predicted label of each row."""
        outputs = self._outputs(X)  # first: NotFittedError before classes_ is looked up
        return self.classes_[np.argmax(outputs, axis=1)]

    def _start(self, y: np.ndarray | None = None, classes: Sequence[str] | None = None) -> None:
        if y is None and classes is None:
            raise ValueError("label is a numeric column; CNNClassifier needs one of class names (e.g. 'fault')")
        self.classes_ = np.unique(y) if y is not None else np.asarray(classes)
        if len(self.classes_) < 2:
            raise ValueError(f"y has the single class {self.classes_.tolist()}; a classifier needs >= 2")

    def _encode(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.searchsorted(self.classes_, y).astype(np.int64), np.ones(len(y), bool)

    def _encode_streamed(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return y.astype(np.int64), np.ones(len(y), bool)  # TorchWindows gives indices into classes_ already

    def _n_outputs(self) -> int:
        return len(self.classes_)

    def _loss(self, out: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        return nn.functional.cross_entropy(out, targets)

    def _split(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n_val = max(math.ceil(self.validation_fraction * len(targets)), len(self.classes_))
        return train_test_split(np.arange(len(targets)), test_size=n_val, stratify=targets,
                                random_state=self.random_state)

    def _label_state(self) -> dict:
        return {"classes": self.classes_.tolist()}

    def _set_label_state(self, config: dict) -> None:
        self.classes_ = np.asarray(config["classes"])


class CNNRegressor(RegressorMixin, _CNNBase):
    """Outer-race defect length [mm] of corpus rows from a small 1-D CNN, with a conformal interval.

    Parameters
    ----------
    {common}
    interval_alpha : float
        Miscoverage of :meth:`predict_interval`: the network's quantile heads are at interval_alpha / 2, 0.5 and
        1 - interval_alpha / 2 of log length.

    Attributes
    ----------
    input_spec_, preprocessing_, best_epoch_
        As in :class:`CNNClassifier`.
    history_ : dict
        ``train_loss`` and ``val_loss`` (mean pinball loss of the three heads [log mm]) per epoch.
    conformal_scores_ : numpy.ndarray
        Sorted CQR conformity scores of the validation rows [log mm].

    Notes
    -----
    Only rows with a finite, positive length train (healthy rows have NaN). The heads are fitted on log length
    (lengths span decades, errors are relative) with the pinball loss; then conformalized quantile regression
    (Romano et al. 2019) widens or narrows the outer heads by the ceil((n + 1)(1 - alpha))-th smallest of the
    n validation scores max(q_lo - t, t - q_hi), so that a new row exchangeable with them is covered with
    probability >= 1 - alpha. With fewer than 1 / alpha - 1 validation rows that rank does not exist and the
    largest score is used (with a warning).

    The default representation is ``raw``, unlike the classifier's. The length is written in the time T_i from a
    ball's entry into the defect to its exit impact (~0.06-4 ms for 0.2-7 mm at 1800-900 rpm), which modulates
    the envelope spectrum at 1 / T_i, 15-500 shaft orders, mostly beyond the envelope grid; the raw window shows
    the pulse pair itself. On 600 windows of ``size_regression`` (1 s at 48 kHz, lengths held out by band),
    raw_stride=8: median ``|log(predicted / true)|`` on the 2.1-3.0 mm test band 0.09 (raw) vs 0.72 (envelope). On
    its 2000 windows with the defaults (one thread of a shared 2-core machine): 40 epochs in 4 min; MAE 0.044 mm
    on the validation band (0.7-1 mm), 0.35 mm on the test band (median ``|log ratio|`` 0.14), coverage of the 90 %
    interval 0.91 and 0.97. raw_stride=8 costs ~3x the compute a batch (22 min, two threads, heavier load) and gave
    0.048 mm and 0.12 mm (0.04): more accurate on the unseen band, in this one trial.
    ``patience`` is 15, not 10: that corpus' validation split is a band of lengths (0.7-1 mm) next to the
    untrained network's output (1 mm), so its loss is lowest at epoch 0 and noisy for a dozen epochs after.
    """

    _default_label = "defect_length_mm"

    def __init__(self, representation: str = "raw", fs_hz: float | None = None, max_order: float = 20.0,
                 order_resolution: float = 0.05, background_orders: float = 1.0, log_step: float = 0.005,
                 channels: Sequence[int] = (16, 32, 32), kernel_size: int = 7, raw_stride: int = 16,
                 dropout: float = 0.2, learning_rate: float = 1e-3, weight_decay: float = 1e-4, batch_size: int = 32,
                 max_epochs: int = 40, patience: int = 15, validation_fraction: float = 0.2, random_state: int = 0,
                 progress: bool = False, interval_alpha: float = 0.1) -> None:
        self.representation = representation
        self.fs_hz = fs_hz
        self.max_order = max_order
        self.order_resolution = order_resolution
        self.background_orders = background_orders
        self.log_step = log_step
        self.channels = channels
        self.kernel_size = kernel_size
        self.raw_stride = raw_stride
        self.dropout = dropout
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.random_state = random_state
        self.progress = progress
        self.interval_alpha = interval_alpha

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """Predicted defect length [mm] of each row: the median head (healthy rows get one too: pair the
        regressor with a classifier)."""
        return np.exp(self._heads(X)[:, 1])

    def predict_interval(self, X: pd.DataFrame, alpha: float | None = None) -> np.ndarray:
        """Conformal prediction interval [mm], shape [rows, 2]; it always contains :meth:`predict`.

        ``alpha`` (None: ``interval_alpha``) may differ from ``interval_alpha``: the calibration is redone at
        it from the stored validation scores (valid, if less tight than heads fitted at that alpha).
        """
        alpha = self.interval_alpha if alpha is None else check_range("alpha", alpha, 0.0, 1.0)
        q = self._heads(X)
        lo, hi = self._calibrated(q, alpha)
        return np.exp(np.column_stack([lo, hi]))

    def _heads(self, X: pd.DataFrame) -> np.ndarray:
        return _sorted_heads(self._outputs(X))

    def _calibrated(self, q: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
        """Outer heads moved by the conformal correction, never past the median."""
        c = self._correction(alpha)
        return np.minimum(q[:, 0] - c, q[:, 1]), np.maximum(q[:, 2] + c, q[:, 1])

    def _correction(self, alpha: float) -> float:
        n = len(self.conformal_scores_)
        k = math.ceil((n + 1) * (1 - alpha))
        return float(self.conformal_scores_[min(k, n) - 1])

    def _check_params(self) -> None:
        super()._check_params()
        check_range("interval_alpha", self.interval_alpha, 0.0, 1.0)

    def _start(self, y: np.ndarray | None = None, classes: Sequence[str] | None = None) -> None:
        if classes is not None:
            raise ValueError(f"label is a string column (classes {classes[:3]}); CNNRegressor needs lengths [mm]")

    def _encode(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = np.asarray(y, dtype=float)
        keep = np.isfinite(y)
        if np.any(y[keep] <= 0):
            raise ValueError(f"defect_length_mm={float(y[keep][y[keep] <= 0][0])!r} is out of range; valid range is "
                             "(0, inf) [mm]")
        return np.log(y[keep]).astype(np.float32), keep

    def _n_outputs(self) -> int:
        return 3

    def _quantiles(self) -> torch.Tensor:
        a = float(self.interval_alpha)
        return torch.tensor([a / 2, 0.5, 1 - a / 2])

    def _loss(self, out: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        err = targets[:, None] - out
        q = self._quantiles()
        return torch.maximum(q * err, (q - 1) * err).mean()

    def _split(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n_val = max(math.ceil(self.validation_fraction * len(targets)), 1)
        return train_test_split(np.arange(len(targets)), test_size=n_val, random_state=self.random_state)

    def _finish(self, val_inputs: np.ndarray, val_targets: np.ndarray) -> None:
        q, t = _sorted_heads(_net_outputs(self.net_, val_inputs)), val_targets.astype(float)
        self.conformal_scores_ = np.sort(np.maximum(q[:, 0] - t, t - q[:, 2]))
        a, n = float(self.interval_alpha), len(val_targets)
        if math.ceil((n + 1) * (1 - a)) > n:
            warnings.warn(f"{n} validation rows calibrate the interval; its 1 - alpha = {1 - a:g} guarantee needs "
                          f">= {math.ceil((1 - a) / a)}, so the largest score is used", stacklevel=4)

    def _label_state(self) -> dict:
        return {"conformal_scores": [float(s) for s in self.conformal_scores_]}

    def _set_label_state(self, config: dict) -> None:
        self.conformal_scores_ = np.asarray(config["conformal_scores"], dtype=float)


def _sorted_heads(out: np.ndarray) -> np.ndarray:
    # monotone rearrangement (quantile heads may cross), in float64 so that the interval of a calibration row
    # lands on its target as its score says
    return np.sort(out.astype(float), axis=1)


CNNClassifier.__doc__ = (CNNClassifier.__doc__ or "").replace("{common}", _COMMON_PARAMS_DOC)
CNNRegressor.__doc__ = (CNNRegressor.__doc__ or "").replace("{common}", _COMMON_PARAMS_DOC)
