"""Numbers a person types, read as plain ASCII.

Python's ``int`` and ``float`` read far more than a person means: other scripts' digits (``١``,
``１``), digit groups (``1_0`` is 10), a leading ``+`` and surrounding spaces, and ``float`` reads
``inf`` and ``nan``. These read only ASCII digits with an optional leading ``-``; a real number
may have decimals and an exponent, and must be finite. ``int_arg`` and ``float_arg`` are the same
parsers as argparse types, so that a command's option names itself in the error.
"""

from __future__ import annotations

import argparse
import math
import re

_INT = re.compile(r"-?[0-9]+")
_FLOAT = re.compile(r"-?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][-+]?[0-9]+)?")

_RULE = "plain ASCII digits with an optional leading '-' (no '+', '_', spaces or other scripts' digits)"


class NumberError(ValueError):
    """Text that is not a number as a person writes one, with why."""


def _why(text, expected: str) -> str:
    """What in ``text`` keeps it from being a number, for the message."""
    if not isinstance(text, str):
        return f"not text but {type(text).__name__}"
    if not text:
        return "it is empty"
    if text.startswith("+"):
        return "a leading '+' is not read: write the number without it"
    if "_" in text:
        return "'_' is not read in a number: write the digits together"
    if any(ch.isspace() for ch in text):
        return "it holds whitespace"
    odd = next((ch for ch in text if not ch.isascii()), None)
    if odd is not None:
        return f"{odd!r} (U+{ord(odd):04X}) is not an ASCII character: type the digits 0-9"
    return f"expected {expected}"


def _refuse_infinite(text) -> None:
    """NumberError where ``text`` is a word Python reads as no finite number (nan, inf)."""
    if isinstance(text, str) and text.lstrip("-").lower() in ("nan", "inf", "infinity"):
        raise NumberError(f"{text!r} is not a finite number")


def parse_int(text: str) -> int:
    """A whole number: ``-?[0-9]+``, nothing else; NumberError saying what is wrong."""
    _refuse_infinite(text)
    if not isinstance(text, str) or not _INT.fullmatch(text):
        raise NumberError(f"{text!r} is not a whole number: {_why(text, _RULE)}")
    try:
        return int(text)
    except ValueError:  # more digits than Python converts
        raise NumberError(f"{text[:20]!r}...: a whole number of {len(text)} digits is too long") from None


def parse_float(text: str) -> float:
    """A finite real number: ASCII digits, an optional leading '-', optional decimals and
    exponent (``-1.5``, ``.5``, ``2e-3``); NumberError saying what is wrong."""
    _refuse_infinite(text)
    if not isinstance(text, str) or not _FLOAT.fullmatch(text):
        raise NumberError(f"{text!r} is not a number: {_why(text, _RULE + ', then optional decimals and exponent')}")
    value = float(text)
    if not math.isfinite(value):
        raise NumberError(f"{text!r} is too large to be a finite number")
    return value


def parsed(parse, text: str, error: type[Exception], where: str):
    """``parse(text)`` (parse_int or parse_float), its NumberError raised as ``error`` with
    ``where`` (the file, line and field) before its reason: how a file's reader reports a bad number."""
    try:
        return parse(text)
    except NumberError as e:
        raise error(f"{where}: {e}") from None


def _argument_type(parse):
    """``parse`` as an argparse type: its NumberError becomes argparse's message for the option."""
    def convert(text: str):
        try:
            return parse(text)
        except NumberError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    convert.__name__ = parse.__name__
    convert.__doc__ = f"{parse.__name__} as an argparse type."
    return convert


int_arg = _argument_type(parse_int)
float_arg = _argument_type(parse_float)
