"""Estimators of defect presence, type and size; the paper's timing rule is the classical one."""

from spallsim.models.timing import defect_length_from_events, eq17_length_mm

__all__ = ["defect_length_from_events", "eq17_length_mm"]
