import numpy as np
import pytest

from motioncue.errors import ConfigError
from motioncue.control.model import load_model


def test_paper_model_loads_in_si(model):
    assert model.A.shape == (12, 12) and model.B.shape == (12, 6) and model.C.shape == (12, 12)
    # mm -> m: B scaled by 1e-3, A and C unchanged
    assert model.length_scale_to_m == 1e-3
    assert model.B[2, 1] == pytest.approx(-69.731e-3)
    assert model.A[0, 1] == pytest.approx(1.583)
    # outputs 1-6 are P q, 7-12 are P v with the same P
    assert np.array_equal(model.C[:6, 1::2], model.C[6:, 0::2])
    assert np.all(model.C[:6, 0::2] == 0)


def test_open_loop_unstable_as_reference_note(model):
    ev = np.linalg.eigvals(model.A)
    assert ev.real.max() == pytest.approx(1.3055, abs=1e-3)


def _write(tmp_path, text):
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


def test_wrong_shape_names_key_file_and_expected_shape(tmp_path):
    base = (tmp_path / "x").parent
    src = open(load_model().source).read()
    bad = src.replace("  - [-4.150, 3.815, 0.468, -0.535, -3.526, 4.028]\n  - [0, 0, 0, 0, 0, 0]\n", "  - [-4.150, 3.815, 0.468, -0.535, -3.526, 4.028]\n", 1)
    p = _write(base, bad)
    with pytest.raises(ConfigError, match=r"model\.B: wrong shape \(11, 6\), expected \(12, any\) \(.*m\.yaml\)"):
        load_model(p)


def test_ragged_and_nonfinite_rows(tmp_path):
    src = open(load_model().source).read()
    p = _write(tmp_path, src.replace("[0, 1.583, 0, 0.187,", "[0, .nan, 0, 0.187,"))
    with pytest.raises(ConfigError, match=r"model\.A: non-finite entry at row 0, column 1"):
        load_model(p)
    p = _write(tmp_path, src.replace("[1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]", "[1, 0, 0]", 1))
    with pytest.raises(ConfigError, match=r"model\.A: rows must be non-empty and all the same length"):
        load_model(p)


def test_unknown_key_units_and_broken_yaml(tmp_path):
    src = open(load_model().source).read()
    with pytest.raises(ConfigError, match=r"model\.frobnicate: unknown key"):
        load_model(_write(tmp_path, src + "frobnicate: 1\n"))
    with pytest.raises(ConfigError, match=r"model\.units\.length: .*'furlong'"):
        load_model(_write(tmp_path, src.replace("length: mm", "length: furlong")))
    with pytest.raises(ConfigError, match=r"malformed YAML in .*m\.yaml at line"):
        load_model(_write(tmp_path, "A: [1, 2\nB: ]"))
    with pytest.raises(ConfigError, match="config file not found"):
        load_model(tmp_path / "nope.yaml")


def test_user_model_in_metres(tmp_path):
    text = """units: {length: m}
A: [[0, 0], [1, 0]]
B: [[1], [0]]
C: [[0, 1], [1, 0]]
tracked_outputs: [0]
measured_outputs: [0]
"""
    m = load_model(_write(tmp_path, text))
    assert m.length_scale_to_m == 1.0 and m.E.tolist() == [[0.0, 1.0]]
