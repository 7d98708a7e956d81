"""The conventions every room shares: one angle-wrap rule, units from key names, JSON
cleaning, FILE:LINE errors of YAML files, where analysis/ is found."""

from __future__ import annotations

import doctest
import importlib
import math

import numpy as np
import pytest

from seeprobe.conventions import jsonable, load_yaml_text, studies, unit_of, unwrap_about_deg, wrap_deg

MODULES = ("angles", "jsonclean", "pose", "provenance", "units", "yamlerr")


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_in_the_docstrings_hold(name):
    module = importlib.import_module(f"seeprobe.conventions.{name}")
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0


def test_one_wrap_rule_half_open_at_minus_180():
    a = np.array([-540.0, -180.0, -179.999, 0.0, 179.999, 180.0, 181.0, 900.0])
    w = wrap_deg(a)
    assert np.all((w > -180.0) & (w <= 180.0))
    np.testing.assert_allclose(np.cos(np.radians(w)), np.cos(np.radians(a)), atol=1e-12)
    assert wrap_deg(-180.0) == 180.0 and wrap_deg(180.0) == 180.0
    assert unwrap_about_deg(-170.0, 175.0) == pytest.approx(190.0)


def test_units_and_json_cleaning():
    assert unit_of("error_um") == "um" and unit_of("trial") is None and unit_of("x_mmm") is None
    doc = jsonable({"a": (np.float32(1.5), math.inf), 2: np.array([[1, 2]])})
    assert doc == {"a": [1.5, None], "2": [[1, 2]]}


def test_a_yaml_syntax_error_names_file_and_line():
    with pytest.raises(ValueError, match=r"^m\.yaml:3: not valid YAML$"):
        load_yaml_text("a: 1\nb: 2\nc: d: e\n", "m.yaml")


def test_analysis_dir_lookup(monkeypatch, tmp_path):
    assert (studies.analysis_dir() / "five-axis.yaml").is_file()  # the checkout's
    monkeypatch.setenv("SEEPROBE_ANALYSIS_DIR", str(tmp_path))
    assert studies.analysis_dir() == tmp_path
    assert studies.published_values("five-axis") == {}  # nothing declared there
