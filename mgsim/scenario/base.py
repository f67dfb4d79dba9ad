"""Shared building blocks of the scenario format: the strict base model and quantity types."""

from __future__ import annotations

from difflib import get_close_matches
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    StringConstraints,
    WithJsonSchema,
)

from mgsim.units import Dimension, UnitError, parse_quantity, quantity_pattern

Loc = tuple[str | int, ...]
"""A field path, as pydantic reports it: keys and list indices."""


class StrictModel(BaseModel):
    """Base of every scenario model: unknown keys are errors, instances are immutable."""

    model_config = ConfigDict(
        extra="forbid",
        frozen=True,
        strict=True,
        validate_default=True,
        populate_by_name=False,
    )


def _quantity(dimension: Dimension) -> Any:
    def convert(value: object) -> float:
        try:
            return parse_quantity(value, dimension)
        except UnitError as exc:
            raise ValueError(str(exc)) from None

    schema = {
        "anyOf": [
            {"type": "number"},
            {"type": "string", "pattern": quantity_pattern()},
        ],
        "x-unit": dimension.value,
    }
    return (BeforeValidator(convert), WithJsonSchema(schema))


Resistance = Annotated[float, *_quantity(Dimension.RESISTANCE)]
"""Resistance [ohm]: a number in ohm or a string such as ``"0.151 ohm"``."""
Inductance = Annotated[float, *_quantity(Dimension.INDUCTANCE)]
"""Inductance [H]: a number in henry or a string such as ``"4.21 mH"``."""
Capacitance = Annotated[float, *_quantity(Dimension.CAPACITANCE)]
"""Capacitance [F]: a number in farad or a string such as ``"20 uF"``."""
Time = Annotated[float, *_quantity(Dimension.TIME)]
"""Time [s]: a number in seconds or a string such as ``"100 us"``."""
Voltage = Annotated[float, *_quantity(Dimension.VOLTAGE)]
"""Voltage [V]: a number in volt or a string such as ``"380 V"``."""
Power = Annotated[float, *_quantity(Dimension.POWER)]
"""Apparent power [VA]: a number in VA or a string such as ``"10 kVA"``."""
Frequency = Annotated[float, *_quantity(Dimension.FREQUENCY)]
"""Frequency [Hz]: a number in hertz or a string such as ``"60 Hz"``."""

Identifier = Annotated[str, StringConstraints(pattern=r"^[A-Za-z][A-Za-z0-9_\-]*$")]
"""Component identifier: a letter, then letters, digits, ``_`` or ``-``."""


def unknown(kind: str, ident: str, known: set[str]) -> str:
    """ "unknown bus 'B9'; did you mean 'B1'?" (or the known ids when none is close)."""
    close = get_close_matches(ident, sorted(known), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(sorted(known))}"
    return f"unknown {kind} {ident!r}{hint}"
