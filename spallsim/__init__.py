"""spallsim: labelled synthetic vibration of defective rolling-element bearings."""

__version__ = "0.1.0"
