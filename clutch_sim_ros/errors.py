"""One error family for the whole package.

Members also inherit a built-in so callers can catch either (python-can style).
Every message names the place (file, line, field, time) and the offending value.
"""
from __future__ import annotations

__all__ = [
    "ClutchSimError",
    "ConfigError",
    "CodecError",
    "SimulationError",
    "FitError",
]


class ClutchSimError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(ClutchSimError, ValueError):
    """A configuration file or parameter is wrong (unknown/missing key, bad value)."""


class CodecError(ClutchSimError, ValueError):
    """A log, bag or frame cannot be read or written (names file/line/field)."""


class SimulationError(ClutchSimError, ArithmeticError):
    """The integrator failed (divergence, NaN, step-size collapse); names time and state."""


class FitError(ClutchSimError, RuntimeError):
    """A calibration or effect fit could not be carried out."""
