"""motioncue.io's JSON cleaner: the one every JSON output goes through (the commands', MCAP messages)."""

import json
import math

import numpy as np

from motioncue.io import json_clean


def test_non_finite_numbers_become_null_and_numpy_scalars_python_numbers():
    x = {"a": 1.5, "b": math.nan, "c": (1, math.inf, np.float64(2.5), np.float32(-math.inf)), "d": np.int64(3),
         "e": {"f": True, "g": None, "h": "text"}}
    out = json_clean(x)
    assert out == {"a": 1.5, "b": None, "c": [1, None, 2.5, None], "d": 3, "e": {"f": True, "g": None, "h": "text"}}
    assert type(out["d"]) is int and type(out["c"][2]) is float and out["e"]["f"] is True
    json.dumps(out, allow_nan=False)


def test_private_keys_are_left_out_only_when_asked():
    x = {"kept": 1, "_arrays": [1.0], "inner": [{"_t": 0.0, "v": math.nan}]}
    assert json_clean(x, drop_private=True) == {"kept": 1, "inner": [{"v": None}]}
    assert json_clean(x) == {"kept": 1, "_arrays": [1.0], "inner": [{"_t": 0.0, "v": None}]}
