"""Number formatting of reports: uncertainties to 2 significant digits, values to match."""

from __future__ import annotations

import pytest

from seeprobe.report.formatting import (
    column_decimals,
    format_measurement,
    format_number,
    format_pvalue,
    format_uncertainty,
    format_value,
    humanize_key,
    label,
    split_unit,
)

M = "\u2212"  # the typographic minus a report prints


@pytest.mark.parametrize(
    ("value", "u", "expected"),
    [
        (765.8312, 10.56, "766 ± 11"),  # U = 11 -> value to units
        (149.91468, 1.0801, "149.9 ± 1.1"),
        (0.40198, 0.35652, "0.40 ± 0.36"),
        (0.0012345, 0.0000456, "0.001234 ± 0.000046"),
        (12345.6, 987.0, "12350 ± 990"),  # U 2 digits in the tens
        (123456.0, 9870.0, "123500 ± 9900"),
        (3.14159, 0.0996, "3.14 ± 0.10"),  # 0.0996 rounds up to 0.10: still 2 digits
        (-0.04, 0.3, f"{M}0.04 ± 0.30"),
        (-0.004, 0.3, "0.00 ± 0.30"),  # never "-0.00"
    ],
)
def test_value_rounded_to_its_uncertainty(value, u, expected):
    assert format_measurement(value, u) == expected


def test_missing_uncertainty_falls_back_to_plain_number():
    assert format_measurement(1.23456789, None) == "1.235"
    assert format_measurement(None, 0.1) == "—"
    assert format_measurement(2.0, 0.0) == "2.000"
    assert format_value(float("nan"), 0.1) == "—"
    assert format_measurement(5.0, 0.5, unit="mm") == "5.00 ± 0.50 mm"


def test_uncertainty_two_significant_digits():
    assert format_uncertainty(0.0011) == "0.0011"
    assert format_uncertainty(2.4130136) == "2.4"
    assert format_uncertainty(35.2) == "35"
    assert format_uncertainty(9.96) == "10"
    assert format_uncertainty(None) == "—"


def test_numbers_and_pvalues():
    assert format_number(0.0) == "0"
    assert format_number(3) == "3"
    assert format_number(-1.5) == f"{M}1.500"
    assert format_number(1.23e-7) == "1.230e" + M + "7"
    assert format_pvalue(0.04999) == "0.0500"
    assert format_pvalue(1e-9) == "<\u00a00.0001"  # never rounded to 0
    assert format_pvalue(None) == "—"


def test_units_in_labels():
    assert split_unit("theta_deg") == ("theta", "°")
    assert label("x_mm") == "x (mm)"
    assert label("theta_deg") == "θ (°)"
    assert humanize_key("mean_abs_um") == "mean abs (µm)"
    assert humanize_key("AP_x_mm") == "AP_x (mm)"
    assert humanize_key("R_up_mm") == "R↑ (mm)"


def test_column_decimals():
    assert column_decimals([700.1234, 12.0]) == 1  # 4 significant digits of 700
    assert column_decimals([0.0123]) == 5
    assert column_decimals([None, float("nan")]) == 3
