"""``mgsim.units.parse_quantity``: unit tests and hypothesis properties."""

from __future__ import annotations

import math
from decimal import Decimal

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgsim.units import UNIT_TABLE, Dimension, UnitError, accepted_units, parse_quantity

# How each dimension is named in error messages ("this field expects an inductance").
NAMES: dict[Dimension, str] = {
    Dimension.RESISTANCE: "a resistance",
    Dimension.INDUCTANCE: "an inductance",
    Dimension.CAPACITANCE: "a capacitance",
    Dimension.TIME: "a time",
    Dimension.VOLTAGE: "a voltage",
    Dimension.POWER: "a power",
    Dimension.FREQUENCY: "a frequency",
}

UNITS: list[tuple[str, Dimension, int]] = sorted(
    (unit, dim, exponent) for unit, (dim, exponent) in UNIT_TABLE.items()
)

# Finite floats whose SI value stays a normal finite float after any prefix (10**-12 .. 10**9).
magnitudes = st.floats(min_value=1e-280, max_value=1e280, allow_nan=False, allow_infinity=False)
scalable = st.one_of(st.just(0.0), magnitudes, magnitudes.map(lambda x: -x))
whitespace = st.text(alphabet=" \t\r\n", max_size=3)


def _si(number_text: str, exponent: int) -> float:
    """The exact SI value of ``number_text`` times 10**exponent, rounded once to a float."""
    return float(Decimal(number_text) * Decimal(10) ** exponent)


# --- examples --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "dimension", "expected"),
    [
        ("4.21 mH", Dimension.INDUCTANCE, 4.21e-3),
        ("20 uF", Dimension.CAPACITANCE, 20e-6),
        ("20 µF", Dimension.CAPACITANCE, 20e-6),  # micro sign
        ("20 μF", Dimension.CAPACITANCE, 20e-6),  # Greek mu
        ("100 us", Dimension.TIME, 100e-6),
        ("0.151 ohm", Dimension.RESISTANCE, 0.151),
        ("1.5 kohm", Dimension.RESISTANCE, 1500.0),
        ("2 MΩ", Dimension.RESISTANCE, 2e6),
        ("380 V", Dimension.VOLTAGE, 380.0),
        ("0.4 kV", Dimension.VOLTAGE, 400.0),
        ("10 kVA", Dimension.POWER, 10e3),
        ("2.5 MW", Dimension.POWER, 2.5e6),
        ("60 Hz", Dimension.FREQUENCY, 60.0),
        ("1e-4 s", Dimension.TIME, 1e-4),
        ("1E3 ms", Dimension.TIME, 1.0),
        (".5 s", Dimension.TIME, 0.5),
        ("5. s", Dimension.TIME, 5.0),
        ("+3 V", Dimension.VOLTAGE, 3.0),
        ("-0.5 ohm", Dimension.RESISTANCE, -0.5),
        ("42", Dimension.TIME, 42.0),  # no unit: already SI
        ("3 pF", Dimension.CAPACITANCE, 3e-12),
        ("7 nH", Dimension.INDUCTANCE, 7e-9),
        ("1 GHz", Dimension.FREQUENCY, 1e9),
    ],
)
def test_examples(text: str, dimension: Dimension, expected: float) -> None:
    assert parse_quantity(text, dimension) == pytest.approx(expected, rel=1e-15)


def test_negative_prefixes_divide_exactly() -> None:
    # "4.21 mH" is the float nearest 0.00421, not 4.21 * 0.001.
    assert parse_quantity("4.21 mH", Dimension.INDUCTANCE) == 0.00421
    assert parse_quantity("20 uF", Dimension.CAPACITANCE) == 2e-05


@pytest.mark.parametrize(
    "text",
    ["4.21 mH", " 4.21 mH", "4.21 mH ", "4.21mH", "\t4.21\tmH\n", "  4.21   mH  ", "\n4.21 mH\r\n"],
)
def test_whitespace_is_tolerated(text: str) -> None:
    assert parse_quantity(text, Dimension.INDUCTANCE) == 0.00421


@pytest.mark.parametrize("value", [True, False, None, [1.0], [], {"value": 1.0}, (1.0,), b"1"])
def test_non_numbers_are_rejected(value: object) -> None:
    with pytest.raises(UnitError):
        parse_quantity(value, Dimension.TIME)


@pytest.mark.parametrize("value", [True, False])
def test_booleans_are_named_in_the_message(value: bool) -> None:
    with pytest.raises(UnitError, match="boolean"):
        parse_quantity(value, Dimension.TIME)


@pytest.mark.parametrize(
    "value", [math.inf, -math.inf, math.nan, "1e999 s", "-1e999 s", "1e300 GHz", "inf s"]
)
def test_non_finite_values_are_rejected(value: object) -> None:
    with pytest.raises(UnitError):
        parse_quantity(value, Dimension.TIME)


def test_integer_beyond_float_range_is_a_unit_error() -> None:
    with pytest.raises(UnitError):
        parse_quantity(10**400, Dimension.TIME)


@pytest.mark.parametrize(
    "text", ["", "   ", "mH", "four mH", "4,2 mH", "4.2 m H", "1_000 s", "0x10 s", "1e s", "--1 s"]
)
def test_unreadable_strings_are_rejected(text: str) -> None:
    with pytest.raises(UnitError, match="an inductance"):
        parse_quantity(text, Dimension.INDUCTANCE)


@pytest.mark.parametrize("dimension", list(Dimension))
def test_unknown_unit_names_the_expected_dimension(dimension: Dimension) -> None:
    with pytest.raises(UnitError) as info:
        parse_quantity("4.2 mX", dimension)
    message = str(info.value)
    assert "'mX'" in message
    assert NAMES[dimension] in message
    for unit in accepted_units(dimension):
        assert unit in message


def test_mismatched_unit_names_both_dimensions() -> None:
    with pytest.raises(UnitError) as info:
        parse_quantity("20 uF", Dimension.INDUCTANCE)
    message = str(info.value)
    assert "a capacitance" in message
    assert "expects an inductance [H]" in message


@pytest.mark.parametrize("dimension", list(Dimension))
def test_suggested_units_are_accepted(dimension: Dimension) -> None:
    for unit in accepted_units(dimension):
        assert UNIT_TABLE[unit][0] is dimension
        parse_quantity(f"1 {unit}", dimension)


def test_every_dimension_has_units() -> None:
    dims = {dim for dim, _ in UNIT_TABLE.values()}
    assert dims == set(Dimension)


# --- properties ------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(x=scalable, unit=st.sampled_from(UNITS), space=st.sampled_from(["", " ", "  ", "\t"]))
def test_round_trip_every_unit(x: float, unit: tuple[str, Dimension, int], space: str) -> None:
    symbol, dimension, exponent = unit
    number = repr(x)
    got = parse_quantity(f"{number}{space}{symbol}", dimension)
    assert math.isclose(got, _si(number, exponent), rel_tol=1e-12, abs_tol=0.0)


@settings(max_examples=200, deadline=None)
@given(x=scalable, unit=st.sampled_from(UNITS), digits=st.integers(min_value=0, max_value=17))
def test_round_trip_scientific_notation(
    x: float, unit: tuple[str, Dimension, int], digits: int
) -> None:
    symbol, dimension, exponent = unit
    number = f"{x:.{digits}e}"
    got = parse_quantity(f"{number} {symbol}", dimension)
    assert math.isclose(got, _si(number, exponent), rel_tol=1e-12, abs_tol=0.0)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(allow_nan=False, allow_infinity=False) | st.integers(-(10**300), 10**300),
    dimension=st.sampled_from(list(Dimension)),
)
def test_numbers_pass_through_unchanged(x: float, dimension: Dimension) -> None:
    got = parse_quantity(x, dimension)
    assert type(got) is float
    assert got == float(x)
    assert math.copysign(1.0, got) == math.copysign(1.0, float(x))


@settings(max_examples=200, deadline=None)
@given(x=scalable, dimension=st.sampled_from(list(Dimension)))
def test_a_string_without_unit_is_si(x: float, dimension: Dimension) -> None:
    assert parse_quantity(repr(x), dimension) == x


@settings(max_examples=200, deadline=None)
@given(unit=st.sampled_from(UNITS), dimension=st.sampled_from(list(Dimension)))
def test_units_of_another_dimension_are_rejected(
    unit: tuple[str, Dimension, int], dimension: Dimension
) -> None:
    symbol, unit_dimension, _ = unit
    if unit_dimension is dimension:
        assert parse_quantity(f"2 {symbol}", dimension) > 0
        return
    with pytest.raises(UnitError) as info:
        parse_quantity(f"2 {symbol}", dimension)
    message = str(info.value)
    assert NAMES[dimension] in message
    assert f"[{dimension.value}]" in message


@settings(max_examples=200, deadline=None)
@given(
    number=scalable.map(repr),
    unit=st.text(min_size=1, max_size=6).filter(lambda u: u.strip() not in {"", *UNIT_TABLE}),
    dimension=st.sampled_from(list(Dimension)),
)
def test_unknown_units_are_rejected(number: str, unit: str, dimension: Dimension) -> None:
    with pytest.raises(UnitError) as info:
        parse_quantity(f"{number} {unit}", dimension)
    assert NAMES[dimension] in str(info.value)


@settings(max_examples=200, deadline=None)
@given(
    x=scalable,
    unit=st.sampled_from(UNITS),
    before=whitespace,
    between=whitespace,
    after=whitespace,
)
def test_surrounding_whitespace_does_not_matter(
    x: float, unit: tuple[str, Dimension, int], before: str, between: str, after: str
) -> None:
    symbol, dimension, _ = unit
    plain = parse_quantity(f"{x!r} {symbol}", dimension)
    assert parse_quantity(f"{before}{x!r}{between}{symbol}{after}", dimension) == plain


def _parses_or_unit_error(value: object, dimension: Dimension) -> None:
    try:
        got = parse_quantity(value, dimension)
    except UnitError as exc:
        assert str(exc)
    else:
        assert type(got) is float
        assert math.isfinite(got)


@settings(max_examples=500, deadline=None)
@given(text=st.text(), dimension=st.sampled_from(list(Dimension)))
def test_arbitrary_text_parses_or_raises_unit_error(text: str, dimension: Dimension) -> None:
    _parses_or_unit_error(text, dimension)


@settings(max_examples=500, deadline=None)
@given(
    number=st.one_of(
        st.floats().map(repr),
        st.integers().map(str),
        st.from_regex(r"[+-]?\d*\.?\d*([eE][+-]?\d{0,4})?", fullmatch=True),
    ),
    space=whitespace,
    unit=st.one_of(st.sampled_from(sorted(UNIT_TABLE)), st.text(max_size=5)),
    dimension=st.sampled_from(list(Dimension)),
)
def test_number_like_text_parses_or_raises_unit_error(
    number: str, space: str, unit: str, dimension: Dimension
) -> None:
    _parses_or_unit_error(f"{number}{space}{unit}", dimension)


@settings(max_examples=200, deadline=None)
@given(
    value=st.one_of(
        st.none(),
        st.booleans(),
        st.floats(),
        st.integers(-(10**300), 10**300),
        st.lists(st.integers(), max_size=3),
        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
        st.binary(max_size=4),
    ),
    dimension=st.sampled_from(list(Dimension)),
)
def test_any_value_parses_or_raises_unit_error(value: object, dimension: Dimension) -> None:
    _parses_or_unit_error(value, dimension)
