"""The validation layer (gpdmgraph.validate) and strict JSON output of the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gpdmgraph.cli import main
from gpdmgraph.errors import CameraError, InputError
from gpdmgraph.validate import (
    check_array,
    check_int,
    check_number,
    check_text,
    dumps_strict,
    load_json,
    loads_strict,
)


@pytest.mark.parametrize("value", [True, False, "3", None, 2.5, [1]])
def test_an_integer_is_not_a_bool_float_or_text(value):
    with pytest.raises(InputError, match="field 'frame' must be an integer"):
        check_int(value, "field 'frame'", low=0)


def test_integer_ranges_and_big_values():
    assert check_int(np.int64(7), "n", low=0) == 7
    with pytest.raises(InputError, match="<= 9223372036854775807"):
        check_int(2**63, "n")
    with pytest.raises(InputError, match=">= 0"):
        check_int(-1, "n", low=0)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_numbers_are_finite(value):
    with pytest.raises(InputError, match="finite"):
        check_number(value, "x")


def test_number_range_and_open_bound():
    assert check_number(3, "x", low=0) == 3.0
    with pytest.raises(InputError, match="> 0"):
        check_number(0.0, "x", low=0.0, low_open=True)


@pytest.mark.parametrize("value, fragment", [("a\x00b", "NUL"), ("\ud800", "surrogate"),
                                             ("x" * 5001, "longer than 5000"), (5, "string")])
def test_text_rules(value, fragment):
    with pytest.raises(InputError, match=fragment):
        check_text(value, "label", max_len=5000)


def test_arrays_refuse_strings_nan_and_wrong_shapes():
    with pytest.raises(InputError, match="must hold numbers"):
        check_array(np.array(["a"]), "W")
    with pytest.raises(InputError, match="non-finite"):
        check_array(np.array([1.0, np.nan]), "W")
    with pytest.raises(InputError, match=r"shape \(2,\), expected \(3,\)"):
        check_array(np.zeros(2), "t", shape=(3,))
    with pytest.raises(InputError, match="must hold integers"):
        check_array(np.zeros(2), "space", kind="i")


@pytest.mark.parametrize("text, fragment", [
    ("[" * 100_000, "nested too deeply"), (b"\xff\xfe", "not UTF-8"),
    ('{"a": NaN}', "NaN is not a JSON number"), ('{"a": -Infinity}', "Infinity"),
    ('{"a": "\\ud800"}', "lone surrogate"), ('{"a": 1', "not valid JSON")])
def test_strict_json_in(text, fragment):
    with pytest.raises(CameraError, match=fragment) as info:
        loads_strict(text, error=CameraError, path="camera.json")
    assert str(info.value).startswith("camera.json")


def test_json_file_limits(tmp_path):
    big = tmp_path / "big.json"
    big.write_text("[" + "1," * 1000 + "1]")
    with pytest.raises(InputError, match="2003 bytes, more than 100"):
        load_json(big, max_bytes=100)
    with pytest.raises(InputError, match="is a folder"):
        load_json(tmp_path)


def test_strict_json_out_names_the_field():
    assert json.loads(dumps_strict({"a": np.float32(1.5), "b": np.arange(2)})) == {
        "a": 1.5, "b": [0, 1]}
    with pytest.raises(InputError, match="'runs\\[1\\].mean_error_mm'"):
        dumps_strict({"runs": [{"mean_error_mm": 1.0}, {"mean_error_mm": float("nan")}]})


def test_a_nan_result_is_an_error_not_json(monkeypatch, capsys):
    from gpdmgraph.cli import info

    monkeypatch.setattr(info, "run", lambda args: {"frames": 3, "mean_speed_m_s": float("nan")})
    for flags in (["--json"], []):
        assert main(["info", "07_01", *flags]) == 2
        captured = capsys.readouterr()
        assert captured.out == ""
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and "'mean_speed_m_s' is not a finite number" in lines[0]


def test_out_in_a_missing_folder_is_made(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "m.gpdmgraph.npz"
    assert main(["train", "07_01", "--frames", "1:30", "--method", "gpdm", "--iterations", "2",
                 "--out", str(out), "--json"]) == 0
    assert out.is_file() and json.loads(capsys.readouterr().out)["model"] == str(out)
