"""Validation of the numbers that enter the libraries and the nodes: one place, one phrasing.

Every package checks its vectors and scalars with these functions (configuration fields,
``step`` arguments, decoded messages). Each error message names the quantity, what was
expected and what was wrong, in one form::

    eta: expected shape (5,), got shape (4,)
    nu0: expected shape (5,) of finite numbers, got NaN at index 2: [0.0, 0.0, nan, 0.0, 0.0]
    K: expected shape (5,) with every entry > 0, got -1.0 at index 3: [1.0, 1.0, 1.0, -1.0, 1.0]
    wrench: expected shape (6,) with |entry| <= 10000 [N, N m], got 20000.0 at index 0: [...]
    period: expected a finite number > 0 [s], got -1.0

The exception class is the caller's (``error=``, a :class:`ValueError` subclass such as
``ConfigError`` or ``MessageError``); :class:`ValueError` by default. Pure numpy, no ROS.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['as_vector', 'as_tuple', 'as_scalar', 'as_dt', 'check_bound']


def _unit(unit: str | None) -> str:
    return f' [{unit}]' if unit else ''


def _entry(value: float) -> str:
    """A bad entry as the message shows it (NaN / Inf spelled out)."""
    if math.isnan(value):
        return 'NaN'
    if math.isinf(value):
        return 'Inf' if value > 0 else '-Inf'
    return repr(float(value))


def _rule(lower: float | None, upper: float | None, strict: bool) -> str:
    """The range as text: ``> 0``, ``>= 0``, ``in [a, b]``, ``<= b``."""
    if lower is not None and upper is not None:
        return f'in ({lower:g}, {upper:g})' if strict else f'in [{lower:g}, {upper:g}]'
    if lower is not None:
        return f'{">" if strict else ">="} {lower:g}'
    assert upper is not None
    return f'{"<" if strict else "<="} {upper:g}'


def as_vector(name: str, value: ArrayLike, n: int, *, lower: float | None = None,
              upper: float | None = None, strict: bool = False, bound: float | None = None,
              allow_scalar: bool = False, unit: str | None = None,
              error: type[ValueError] = ValueError) -> NDArray[np.float64]:
    """``value`` as a finite float64 array of shape ``(n,)`` (always a new array).

    Parameters
    ----------
    name : str
        The quantity, as the error message names it.
    value : array_like
        Candidate vector.
    n : int
        Expected length.
    lower, upper : float or None
        Range of every entry (``None``: unbounded on that side).
    strict : bool
        ``True``: the range is open (``> lower``, ``< upper``); ``False``: closed.
    bound : float or None
        Plausibility bound ``|entry| <= bound`` (see :func:`check_bound`).
    allow_scalar : bool
        A scalar is broadcast to ``n`` equal entries.
    unit : str or None
        Unit shown in brackets in the message.
    error : type
        Exception class raised (a :class:`ValueError` subclass).

    Raises
    ------
    ValueError (or ``error``)
        Not numbers, wrong shape, a NaN / Inf entry, an entry outside the range or bound;
        the message names the first offending index.
    """
    shape = f'a scalar or shape ({n},)' if allow_scalar else f'shape ({n},)'
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f'{name}: expected {shape} of numbers{_unit(unit)}, '
                    f'got {value!r}') from None
    if allow_scalar and arr.shape == ():
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise error(f'{name}: expected {shape}{_unit(unit)}, got shape {arr.shape}')
    if not all(map(math.isfinite, arr.tolist())):     # numpy's reduction: 10x slower
        i = int(np.argmin(np.isfinite(arr)))
        raise error(f'{name}: expected {shape} of finite numbers{_unit(unit)}, '
                    f'got {_entry(arr[i])} at index {i}: {arr.tolist()}')
    if lower is not None or upper is not None:
        bad = np.zeros(n, dtype=bool)
        if lower is not None:
            bad |= arr <= lower if strict else arr < lower
        if upper is not None:
            bad |= arr >= upper if strict else arr > upper
        if bad.any():
            i = int(np.argmax(bad))
            raise error(f'{name}: expected {shape} with every entry '
                        f'{_rule(lower, upper, strict)}{_unit(unit)}, '
                        f'got {_entry(arr[i])} at index {i}: {arr.tolist()}')
    if bound is not None:
        check_bound(name, arr, bound, unit=unit, error=error)
    return arr


def as_tuple(name: str, value: ArrayLike, n: int, **checks: Any) -> tuple[float, ...]:
    """:func:`as_vector` returned as a tuple of floats (for frozen, hashable configs)."""
    return tuple(as_vector(name, value, n, **checks).tolist())


def check_bound(name: str, values: NDArray[np.float64], bound: float, *,
                unit: str | None = None, error: type[ValueError] = ValueError
                ) -> NDArray[np.float64]:
    """Check ``|entry| <= bound`` on a finite array (any shape); return it unchanged.

    Raises
    ------
    ValueError (or ``error``)
        The first entry beyond the bound, with its index.
    """
    if values.size:
        flat = np.abs(values).ravel()
        i = int(np.argmax(flat))
        if flat[i] > bound:
            raise error(f'{name}: expected every |entry| <= {bound:g}{_unit(unit)}, '
                        f'got {_entry(values.ravel()[i])} at index {i}: {values.tolist()}')
    return values


def as_scalar(name: str, value: Any, *, lower: float | None = None,
              upper: float | None = None, strict: bool = False, unit: str | None = None,
              error: type[ValueError] = ValueError) -> float:
    """``value`` as a finite float, in the range given.

    Parameters are those of :func:`as_vector` for one number.

    Raises
    ------
    ValueError (or ``error``)
        Not a number, NaN / Inf, or outside the range.
    """
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise error(f'{name}: expected a number{_unit(unit)}, got {value!r}') from None
    in_range = True
    if lower is not None:
        in_range = out > lower if strict else out >= lower
    if upper is not None:
        in_range = in_range and (out < upper if strict else out <= upper)
    if not math.isfinite(out) or not in_range:
        rule = '' if lower is None and upper is None else f' {_rule(lower, upper, strict)}'
        raise error(f'{name}: expected a finite number{rule}{_unit(unit)}, '
                    f'got {_entry(out)}')
    return out


def as_dt(value: Any, name: str = 'dt') -> float:
    """A time step: a finite number > 0 [s] (:func:`as_scalar` with that range)."""
    return as_scalar(name, value, lower=0.0, strict=True, unit='s')
