"""Estimators of defect presence, type and size; the paper's timing rule is the classical one.

The estimators need scikit-learn and the CNNs torch (the optional ``ml`` extra); they are imported when first
used, so the timing rule's functions, the spectra and everything that relies on them work without either.
"""

from typing import Any

from spallsim.models.persist import load, save
from spallsim.models.spectra import Kurtogram, fast_kurtogram, order_spectrum, squared_envelope_spectrum
from spallsim.models.timing import (
    break_length_mm,
    corrected_length_mm,
    defect_length_from_events,
    detect_pass_timing,
    eq17_length_mm,
    floor_length_mm,
)

# estimators needing the optional extras, by module: scikit-learn (envelope, timing_rule, event_detector,
# pass_size), torch (cnn)
_LAZY = {"EnvelopeClassifier": "envelope", "EnvelopeFeatures": "envelope", "EnvelopeRegressor": "envelope",
         "EnvelopeLineRule": "envelope", "bpfo_score": "envelope", "TimingRuleEstimator": "timing_rule",
         "EventDetector": "event_detector", "PassSizeRegressor": "pass_size", "CNNClassifier": "cnn",
         "CNNRegressor": "cnn", "Preprocessing": "cnn"}

__all__ = [*_LAZY, "Kurtogram", "break_length_mm", "corrected_length_mm", "defect_length_from_events",
           "detect_pass_timing", "eq17_length_mm", "fast_kurtogram", "floor_length_mm", "load", "order_spectrum",
           "save", "squared_envelope_spectrum"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"spallsim.models.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'spallsim.models' has no attribute {name!r}")
