"""Physical quantities written with a unit: ``"4.21 mH"``, ``"20 uF"``, ``"100 us"``.

One small converter used by every scenario field that holds a physical quantity. A plain
number is taken to be in SI units already; a string is ``<number> <unit>`` (the space is
optional) and is converted to SI. Unknown units, and units of another dimension than the field
expects, are errors that name the units the field accepts.
"""

from __future__ import annotations

import math
import re
from enum import StrEnum


class Dimension(StrEnum):
    """Dimensions a scenario quantity can have, with their SI unit symbol as value."""

    RESISTANCE = "ohm"
    INDUCTANCE = "H"
    CAPACITANCE = "F"
    TIME = "s"
    VOLTAGE = "V"
    POWER = "VA"
    FREQUENCY = "Hz"


# Decimal exponent of each prefix. Negative exponents divide by an exact power of ten, so
# "4.21 mH" becomes exactly the float nearest 0.00421.
_PREFIXES: dict[str, int] = {
    "G": 9,
    "M": 6,
    "k": 3,
    "": 0,
    "m": -3,
    "u": -6,
    "µ": -6,
    "μ": -6,
    "n": -9,
    "p": -12,
}

# Base symbols of each dimension; every prefix above combines with every symbol.
_SYMBOLS: dict[Dimension, tuple[str, ...]] = {
    Dimension.RESISTANCE: ("ohm", "Ohm", "Ω"),
    Dimension.INDUCTANCE: ("H",),
    Dimension.CAPACITANCE: ("F",),
    Dimension.TIME: ("s",),
    Dimension.VOLTAGE: ("V",),
    Dimension.POWER: ("VA", "W"),
    Dimension.FREQUENCY: ("Hz",),
}

# The prefixes worth suggesting for each dimension in an error message.
_SUGGESTED: dict[Dimension, tuple[str, ...]] = {
    Dimension.RESISTANCE: ("ohm", "mohm", "kohm"),
    Dimension.INDUCTANCE: ("H", "mH", "uH"),
    Dimension.CAPACITANCE: ("F", "mF", "uF", "nF"),
    Dimension.TIME: ("s", "ms", "us"),
    Dimension.VOLTAGE: ("V", "kV"),
    Dimension.POWER: ("VA", "kVA", "MVA", "W", "kW", "MW"),
    Dimension.FREQUENCY: ("Hz", "kHz"),
}

_NAMES: dict[Dimension, str] = {
    Dimension.RESISTANCE: "a resistance",
    Dimension.INDUCTANCE: "an inductance",
    Dimension.CAPACITANCE: "a capacitance",
    Dimension.TIME: "a time",
    Dimension.VOLTAGE: "a voltage",
    Dimension.POWER: "a power",
    Dimension.FREQUENCY: "a frequency",
}


def _build_table() -> dict[str, tuple[Dimension, int]]:
    table: dict[str, tuple[Dimension, int]] = {}
    for dim, symbols in _SYMBOLS.items():
        for symbol in symbols:
            for prefix, exponent in _PREFIXES.items():
                table[prefix + symbol] = (dim, exponent)
    return table


UNIT_TABLE: dict[str, tuple[Dimension, int]] = _build_table()
"""Every accepted unit spelling mapped to its dimension and its decimal exponent to SI."""

_QUANTITY = re.compile(
    r"^\s*(?P<number>[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(?P<unit>\S*)\s*$"
)


class UnitError(ValueError):
    """A quantity string that cannot be read as the expected dimension."""


def accepted_units(dimension: Dimension) -> tuple[str, ...]:
    """Return the unit spellings suggested to users for ``dimension``."""
    return _SUGGESTED[dimension]


def parse_quantity(value: object, dimension: Dimension) -> float:
    """Convert a number (SI) or a ``"<number> <unit>"`` string to a float in SI units.

    Parameters
    ----------
    value
        A real number, already in the SI unit of ``dimension``, or a string such as
        ``"4.21 mH"``. A string without a unit is read as SI.
    dimension
        The dimension the field expects.

    Returns
    -------
    float
        The value in the SI unit of ``dimension`` (ohm, H, F, s, V, VA or Hz).

    Raises
    ------
    UnitError
        For a boolean, a non-numeric string, an unknown unit, a unit of another dimension, or a
        value that is not finite.
    """
    if isinstance(value, bool):
        raise UnitError(f"expected {_NAMES[dimension]}, got a boolean")
    if isinstance(value, int | float):
        try:
            number = float(value)
        except OverflowError:
            raise UnitError("the number is not a finite float (too large)") from None
    elif isinstance(value, str):
        match = _QUANTITY.match(value)
        if match is None:
            raise UnitError(
                f"cannot read {value!r} as {_NAMES[dimension]}: write a number and a unit, "
                f"for example '{_example(dimension)}'"
            )
        number = float(match["number"])
        unit = match["unit"]
        if unit:
            if unit not in UNIT_TABLE:
                raise UnitError(
                    f"unknown unit {unit!r} in {value!r}; {_NAMES[dimension]} accepts "
                    f"{', '.join(accepted_units(dimension))}"
                )
            unit_dim, exponent = UNIT_TABLE[unit]
            if unit_dim is not dimension:
                raise UnitError(
                    f"{value!r} is {_NAMES[unit_dim]}, but this field expects "
                    f"{_NAMES[dimension]} [{dimension.value}]"
                )
            number = number * 10**exponent if exponent >= 0 else number / 10 ** (-exponent)
    else:
        raise UnitError(
            f"expected {_NAMES[dimension]} as a number in {dimension.value} or a string such as "
            f"'{_example(dimension)}', got {type(value).__name__}"
        )
    if not math.isfinite(number):
        raise UnitError(f"{value!r} is not a finite number")
    return number


def _example(dimension: Dimension) -> str:
    return {
        Dimension.RESISTANCE: "0.151 ohm",
        Dimension.INDUCTANCE: "4.21 mH",
        Dimension.CAPACITANCE: "20 uF",
        Dimension.TIME: "100 us",
        Dimension.VOLTAGE: "380 V",
        Dimension.POWER: "10 kVA",
        Dimension.FREQUENCY: "60 Hz",
    }[dimension]


def quantity_pattern() -> str:
    """Return a regular expression (JSON-Schema flavour) for a quantity string."""
    return r"^\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*\S*\s*$"
