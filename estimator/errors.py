"""The package's own error types, and the checkers that raise them at the public boundary.

Every message says what was expected and what came: ``"<name>: expected <what>, got <what>"``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


class EstimatorError(ValueError):
    """Bad input to the estimator: the message says what was expected and what came.

    Subclasses ``ValueError`` so callers that already catch bad values keep working.
    """


class ModelError(EstimatorError):
    """A robot model that cannot be used: missing file, no cylinder links, bad geometry."""


# Array dtypes taken as numbers: floats and integers. Refused: bool (not a quantity), complex
# (the imaginary part would be dropped), strings and bytes (parsed, silently), datetime64 and
# timedelta64 (turned into counts of their unit), object (anything at all), masked arrays
# (the mask would be ignored).
_NUMERIC_KINDS = "fiu"


def _shown(x, limit: int = 40) -> str:
    """A short description of a value for an error message: its type and a clipped repr."""
    text = repr(x)
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{type(x).__name__} {text}"


def check_vector(name: str, x, size: int, error: type[Exception] = EstimatorError) -> np.ndarray:
    """Return ``x`` as a finite float64 vector of shape ``(size,)``, or raise ``error``
    (EstimatorError; the app's modules pass their own) saying what was expected and what came.

    Taken: sequences and arrays of floats or integers. Refused with the dtype named: bool,
    complex, string, bytes, datetime, object and masked arrays, and Python integers too large
    for a float.
    """
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (size,):
        # The hot path (a float64 vector of the right shape): a copy, checked finite (a few
        # entries as Python floats: fewer calls than numpy's isfinite and all).
        arr = x.copy()
        if all(map(math.isfinite, arr.tolist())) if size <= 64 else np.isfinite(arr).all():
            return arr
    what = f"real numbers (a float or integer array) of shape ({size},)"
    if isinstance(x, np.ma.MaskedArray):
        raise error(f"{name}: expected {what}, got a masked array (its mask would be ignored)")
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged or unconvertible
        raise error(f"{name}: expected {what}, got {type(x).__name__} ({exc})") from exc
    if arr.dtype.kind == "O":
        try:
            with np.errstate(all="ignore"):  # only probing why: refused either way
                np.asarray(x, dtype=np.float64)
        except OverflowError as exc:
            raise error(f"{name}: expected {what}, got an integer too large for a float") from exc
        except (TypeError, ValueError):
            pass
        raise error(f"{name}: expected {what}, got {type(x).__name__} of dtype object")
    if arr.dtype.kind not in _NUMERIC_KINDS:
        raise error(f"{name}: expected {what}, got dtype {arr.dtype}")
    if arr.shape != (size,):
        raise error(f"{name}: expected shape ({size},), got {arr.shape}")
    with np.errstate(over="ignore"):  # a float128 beyond float64 becomes inf, refused below
        arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr)).tolist()
        raise error(f"{name}: expected finite values, got NaN/inf at index {bad}")
    return arr


def _not_a_number(x) -> bool:
    """Bools and numpy's timedelta64 (an integer subclass) are registered as numbers but are
    not quantities here."""
    return isinstance(x, (bool, np.bool_, np.timedelta64))


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    if math.isinf(lo) and math.isinf(hi):
        return ""
    if math.isinf(hi):
        return f"{'>' if lo_open else '>='} {lo:g}"
    if math.isinf(lo):
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def check_real(
    name: str,
    x,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
    error: type[Exception] = EstimatorError,
) -> float:
    """Return ``x`` as a finite float in the interval from ``lo`` to ``hi`` (closed unless
    ``lo_open`` / ``hi_open``), or raise ``error``. Refused: bools, strings, arrays, NaN, inf,
    integers too large for a float."""
    if type(x) is float and lo <= x <= hi and not (  # the hot path: no message to build
            (lo_open and x == lo) or (hi_open and x == hi)) and math.isfinite(x):
        return x
    unit = f" [{unit}]" if unit else ""
    interval = _interval(lo, hi, lo_open, hi_open)
    want = f"a finite real number{unit}" if not interval else f"a real number {interval}{unit}"
    if isinstance(x, np.ndarray) and x.shape == () and x.dtype.kind in _NUMERIC_KINDS:
        x = x.item()  # a 0-d array, as optimizers may pass
    if _not_a_number(x) or not isinstance(x, numbers.Real):
        raise error(f"{name}: expected {want}, got {_shown(x)}")
    try:
        with np.errstate(over="ignore"):  # a longdouble beyond float64 becomes inf: refused
            v = float(x)
    except OverflowError as exc:
        raise error(f"{name}: expected {want}, got an integer too large for a float") from exc
    if not (math.isfinite(v) and lo <= v <= hi) or (lo_open and v == lo) or (hi_open and v == hi):
        raise error(f"{name}: expected {want}, got {v!r}")
    return v


def check_int(
    name: str, x, lo: int, hi: int | None = None, error: type[Exception] = EstimatorError
) -> int:
    """Return ``x`` as an int in [lo, hi] (no upper bound when hi is None), or raise ``error``.
    Refused: bools, floats (even 4.0), strings."""
    want = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
    if _not_a_number(x) or not isinstance(x, numbers.Integral):
        raise error(f"{name}: expected {want}, got {_shown(x)}")
    v = int(x)
    if v < lo or (hi is not None and v > hi):
        raise error(f"{name}: expected {want}, got {_shown(v)}")
    return v


def check_bool(name: str, x, error: type[Exception] = EstimatorError) -> bool:
    """Return ``x`` as a bool (True/False or numpy's), or raise ``error``: "no", 0 and 1 are
    not bools."""
    if not isinstance(x, (bool, np.bool_)):
        raise error(f"{name}: expected True or False, got {_shown(x)}")
    return bool(x)


def check_choice(name: str, x, choices: tuple[str, ...], error=EstimatorError) -> str:
    """Return ``x`` if it is one of the strings ``choices``, or raise ``error``."""
    if not (isinstance(x, str) and x in choices):
        raise error(f"{name}: expected one of {choices}, got {_shown(x)}")
    return str(x)
