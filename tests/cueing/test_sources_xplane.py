"""X-Plane's DATA rows (11 and 12) and RREF replies, built from the documented layouts: units, signs, refusals.

The axial and side g-load signs follow ArduPilot's mapping (x = +axial, y = +side); X-Plane's
DataRefs.txt does not state them and no X-Plane was at hand to check (docs/sources.md)."""

import math

import numpy as np
import pytest

from _support.packets import G, coordinated_turn, steady_climb, xp_data, xp_rows, xp_rref
from motioncue.cueing.sources import xplane
from motioncue.cueing.sources.packet import EULER, F, SAMPLE_SIZE, SIM_T, VC, W, PacketError

CASES = {
    "turn-right-30": coordinated_turn(math.radians(30), 60.0),
    "climb-8": steady_climb(math.radians(8)),
    "level-1g": {"phi": 0.0, "theta": 0.0, "f_mps2": (0.0, 0.0, -G), "expect_pqr": (0.0, 0.0, 0.0)},
}


def _motion(case):
    return dict(f_mps2=case["f_mps2"], pqr_rad_s=case["expect_pqr"],
                euler_rad=(case.get("phi", 0.0), case.get("theta", 0.0), 0.3))


@pytest.mark.parametrize("version", [11, 12])
@pytest.mark.parametrize("name", list(CASES))
def test_data_rows_give_the_motion(name, version):
    case = CASES[name]
    out = np.zeros(SAMPLE_SIZE)
    xplane.decode_data_into(xp_data(xp_rows(**_motion(case), version=version)), out, version)
    assert out[F] == pytest.approx(case["f_mps2"], abs=1e-5)
    assert out[W] == pytest.approx(case["expect_pqr"], abs=1e-6)
    assert out[EULER] == pytest.approx((case.get("phi", 0.0), case.get("theta", 0.0), 0.3), abs=1e-6)
    assert out[VC] == pytest.approx(100 * 0.514444) and out[SIM_T] == 10.0
    if name.startswith("turn"):
        assert out[4] > 0 and out[5] > 0 and out[2] < -G     # right turn: pitching and yawing right, > 1 g


def test_version_11_and_12_rate_rows_differ():
    rows = xp_rows(f_mps2=(0, 0, -G), pqr_rad_s=(0.1, 0.2, 0.3), euler_rad=(0, 0, 0), version=12)
    out = np.zeros(SAMPLE_SIZE)
    xplane.decode_data_into(xp_data(rows), out, 11)          # XP12 rows read as XP11: wrong order and unit
    assert not np.allclose(out[W], (0.1, 0.2, 0.3), atol=1e-3)


@pytest.mark.parametrize("buf, reason, match", [
    (xp_data({3: [1.0]}), "missing_rows", r"lacks row\(s\) 4 \(g-load\), 16 \(angular velocities\), 17"),
    (b"DATB\x00" + b"\0" * 36, "header", r"expected b'DATA'"),
    (b"DATA\x00" + b"\0" * 30, "short", r"not 5 \+ a multiple of 36"),
    (xp_data({4: [0, 0, 0, 0, math.nan, 0, 0], 16: [0, 0, 0], 17: [0, 0, 0]}), "nonfinite", r"non-finite or -999"),
    (xp_data({4: [0, 0, 0, 0, 1.0, 0], 16: [0, 0, 0], 17: [0, 0, 0]}), "nonfinite", r"-999"),
])
def test_data_refusals(buf, reason, match):
    with pytest.raises(PacketError, match=match) as e:
        xplane.decode_data_into(buf, np.zeros(SAMPLE_SIZE))
    assert e.value.reason == reason


def _rref_values(case):
    f, (p, q, r) = case["f_mps2"], case["expect_pqr"]
    idx = {slot: i for i, (_, slot, _) in enumerate(xplane.RREF_DATAREFS)}
    v = {"p": p, "q": q, "r": r, "g_nrml": -f[2] / G, "g_axil": f[0] / G, "g_side": f[1] / G,
         "phi": math.degrees(case.get("phi", 0.0)), "theta": math.degrees(case.get("theta", 0.0)), "psi": 17.0}
    return {idx[k]: x for k, x in v.items()}


@pytest.mark.parametrize("name", list(CASES))
def test_rref_replies_give_the_motion_even_when_split(name):
    case = CASES[name]
    pairs = list(_rref_values(case).items())
    dec = xplane.RrefDecoder()
    out = np.zeros(SAMPLE_SIZE)
    with pytest.raises(PacketError, match=r"no value yet for .*phi"):
        dec.decode_into(xp_rref(dict(pairs[:5])), out)          # the first half of the values
    dec.decode_into(xp_rref(dict(pairs[5:])), out)
    assert out[F] == pytest.approx(case["f_mps2"], abs=1e-5)
    assert out[W] == pytest.approx(case["expect_pqr"], abs=1e-6)
    assert out[EULER][:2] == pytest.approx((case.get("phi", 0.0), case.get("theta", 0.0)), abs=1e-6)


def test_rref_request_layout():
    r = xplane.rref_request(3, "sim/flightmodel/forces/g_nrml", 60)
    assert len(r) == 413 and r[:5] == b"RREF\x00" and int.from_bytes(r[5:9], "little") == 60
    assert int.from_bytes(r[9:13], "little") == 3 and r[13:].rstrip(b"\0") == b"sim/flightmodel/forces/g_nrml"
    assert len(xplane.rref_requests(60)) == len(xplane.RREF_DATAREFS)
