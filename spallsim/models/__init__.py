"""Estimators of defect presence, type and size; the paper's timing rule is the classical one.

The envelope estimators need scikit-learn (the optional ``ml`` extra); they are imported when first used,
so the timing rule, the spectra and everything that relies on them work without it.
"""

from spallsim.models.spectra import Kurtogram, fast_kurtogram, order_spectrum, squared_envelope_spectrum
from spallsim.models.timing import defect_length_from_events, eq17_length_mm

_ENVELOPE = ("EnvelopeClassifier", "EnvelopeFeatures", "EnvelopeRegressor", "bpfo_score")

__all__ = [*_ENVELOPE, "Kurtogram", "defect_length_from_events", "eq17_length_mm", "fast_kurtogram",
           "order_spectrum", "squared_envelope_spectrum"]


def __getattr__(name):
    if name in _ENVELOPE:
        from spallsim.models import envelope
        return getattr(envelope, name)
    raise AttributeError(f"module 'spallsim.models' has no attribute {name!r}")
