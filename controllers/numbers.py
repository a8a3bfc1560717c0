"""One parser for gain and vector input: a fixed count of finite numbers, or a reason why not.

Every way a gain matrix or a pair of angles reaches the package goes through
:func:`parse_numbers`: the command line's text (``--kp=-20,5,5,-10`` or a JSON list), Python
lists, numpy arrays, YAML values, and the nodes' typed parameter arrays (``doubles=True``: no text,
ints and floats only, as rclpy's DOUBLE_ARRAY holds). Each refusal names the input, the value and
what is allowed, in one line.

Every number read from text goes through :func:`parse_float` or :func:`parse_int` (and the
argparse types :func:`real` and :func:`integer` that wrap them): ASCII only. Python's own
``float()`` and ``int()`` also read other scripts' digits ('\u0663' is 3), full-width ones and
underscores ('1_0' is 10): text that is no number a user meant.
"""

from __future__ import annotations

import argparse
import json
import math
import numbers
import re
from typing import Any

import numpy as np

from planar_arm_sim.errors import GainError

N_DOF = 2
MATRIX = '4 numbers (a 2x2 matrix, row-major)'
# What float() reads, in ASCII: digits, a point, an exponent, a sign; inf, infinity, nan.
_FLOAT = re.compile(r'[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf(?:inity)?|nan)',
                    re.IGNORECASE)
_INTEGER = re.compile(r'[+-]?[0-9]+')
_SPACE = ' \t\n\r\f\v'
ASCII_ONLY = "written in ASCII: digits 0-9, '.', 'e', a sign"


def parse_float(text: str, label: str, error: type[Exception] = GainError) -> float:
    """Return the number ``text`` writes in ASCII, or raise ``error`` naming ``label`` and it."""
    stripped = text.strip(_SPACE)
    if not _FLOAT.fullmatch(stripped):
        raise error(f'{label} is not a number: {stripped!r} (numbers are {ASCII_ONLY})')
    return float(stripped)


def parse_int(text: str, label: str, error: type[Exception] = GainError) -> int:
    """Return the integer ``text`` writes in ASCII digits, or raise ``error`` saying why not."""
    stripped = text.strip(_SPACE)
    if not _INTEGER.fullmatch(stripped):
        raise error(f'{label} is not an integer: {stripped!r} (ASCII digits 0-9, a sign)')
    return int(stripped)


def real(text: str) -> float:
    """Return a float option's value (argparse's ``type=``): ASCII only, else argparse's error."""
    try:
        return parse_float(text, 'value', ValueError)
    except ValueError:
        raise argparse.ArgumentTypeError(f'invalid float value: {text!r} (numbers are '
                                         f'{ASCII_ONLY})') from None


def integer(text: str) -> int:
    """Return an integer option's value (argparse's ``type=``): ASCII digits only."""
    try:
        return parse_int(text, 'value', ValueError)
    except ValueError:
        raise argparse.ArgumentTypeError(f'invalid int value: {text!r} (ASCII digits 0-9, a '
                                         'sign)') from None


def parse_numbers(value: Any, name: str, length: int, *, what: str | None = None,
                  rows: int = 0, text: bool = True, doubles: bool = False,
                  error: type[Exception] = GainError) -> np.ndarray:
    """Return ``length`` finite floats from ``value`` (flat), or raise ``error`` saying why.

    ``what`` describes the whole in messages (default ``'<length> numbers'``); ``rows`` > 0
    also accepts the nesting ``rows`` x ``length // rows`` (a matrix's rows); ``text``: strings
    are read too ('1,2' or '[1, 2]', and '1' as an item); ``doubles``: a typed parameter array
    (no text; the messages say doubles and elements, as the nodes do).
    """
    text = text and not doubles
    what = what or (f'an array of {length} doubles' if doubles else f'{length} numbers')
    if isinstance(value, str) and text:
        stripped = value.strip()
        try:
            value = (json.loads(stripped) if stripped.startswith('[')
                     else stripped.split(','))
        except json.JSONDecodeError as err:
            raise error(f'{name}: not a JSON list of {length} numbers: {value!r} '
                        f'({err.msg})') from None
    if hasattr(value, 'tolist') and not isinstance(value, str):  # numpy, array.array
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise error(f'{name} must be {what}; got {value!r}')
    flat = _flatten(value, name, rows, length, error) if rows and not doubles else list(value)
    if len(flat) != length:
        if doubles:
            raise error(f'{name} must have {length} elements; got {len(flat)}: {flat}')
        raise error(f'{name} must have exactly {what}; got {len(flat)}: {flat!r}')
    return np.array([_number(x, f'{name}[{i}]', text, doubles, error)
                     for i, x in enumerate(flat)], dtype=float)


def _flatten(value: list | tuple, name: str, rows: int, length: int,
             error: type[Exception]) -> list:
    nested = [isinstance(row, (list, tuple)) for row in value]
    if not any(nested):
        return list(value)
    # A nesting must be the matrix itself: its rows, not any grouping of the numbers.
    cols = length // rows
    if not all(nested) or len(value) != rows or any(len(row) != cols for row in value):
        shape = [len(row) if isinstance(row, (list, tuple)) else 'number' for row in value]
        raise error(f'{name} as nested rows must be {rows} rows of {cols} numbers (a '
                    f'{rows}x{cols} matrix); got rows {shape}: {value!r}')
    return [x for row in value for x in row]


def _number(x: Any, label: str, text: bool, doubles: bool, error: type[Exception]) -> float:
    if doubles:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise error(f'{label} must be a double; got {x!r}')
    elif isinstance(x, str) and text:
        x = parse_float(x, label, error)
    elif isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise error(f'{label} is not a number: {x!r}')
    if not math.isfinite(float(x)):
        raise error(f'{label} must be finite; got {float(x)}')
    return float(x)


def parse_matrix(value: Any, name: str, error: type[Exception] = GainError,
                 text: bool = True) -> np.ndarray:
    """Four numbers, row-major (or a 2x2 nesting), as a finite 2x2 float matrix."""
    return parse_numbers(value, name, N_DOF * N_DOF, what=MATRIX, rows=N_DOF, text=text,
                         error=error).reshape(N_DOF, N_DOF)


def parse_vector(value: Any, name: str, length: int = N_DOF, error: type[Exception] = GainError,
                 text: bool = True, what: str | None = None) -> np.ndarray:
    """``length`` numbers (text, a list or an array) as a finite float vector."""
    return parse_numbers(value, name, length, what=what, text=text, error=error)
