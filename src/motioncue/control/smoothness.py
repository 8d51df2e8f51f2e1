"""How smooth a leg-command stream is: the per-period voltage step and the line at the FDM rate.

Issue 18: a shaper that re-plans at every 120 Hz target switched its whole acceleration
budget on and off, a +-3.6 V square wave at the FDM rate that log.csv (120 Hz) hid by
aliasing. These two figures measure it from the 1 kHz commands, wherever they were
recorded (the in-process flight's control-rate log, ``legs/command`` over zenoh):

- :func:`voltage_step_p99_v`: the 99th percentile over periods of the largest per-leg
  voltage change from one period to the next (V);
- :func:`line_amplitude_v`: the amplitude (V, peak) of the sinusoid at a given frequency
  (the FDM rate) in the voltages, the largest over the legs, from a Hann-windowed
  discrete Fourier sum at that exact frequency (timestamps may have gaps).
"""

from __future__ import annotations

import numpy as np


def voltage_step_p99_v(u_v: np.ndarray, t_s: np.ndarray | None = None, period_s: float | None = None) -> float:
    """99th percentile of ``max_i |u_i[k] - u_i[k-1]|`` over consecutive periods (V).

    Parameters
    ----------
    u_v : (M, m) array
        Commanded voltages, one row per control period (V).
    t_s : (M,) array, optional
        Their times (s). With it, a pair counts only if its spacing is within half a
        period of ``period_s`` (missed periods and gaps are not steps of the stream).
    period_s : float, optional
        The control period (s); default: the median spacing of ``t_s``.

    Returns
    -------
    float
        0.0 for fewer than two periods.
    """
    u = np.asarray(u_v, float)
    if u.ndim != 2 or len(u) < 2:
        return 0.0
    du = np.abs(np.diff(u, axis=0)).max(axis=1)
    if t_s is not None:
        t = np.asarray(t_s, float)
        dt = np.diff(t)
        T = float(np.median(dt)) if period_s is None else float(period_s)
        du = du[np.abs(dt - T) <= 0.5 * T]
    if not len(du):
        return 0.0
    return float(np.percentile(du, 99))


def line_amplitude_v(u_v: np.ndarray, t_s: np.ndarray, f_hz: float) -> float:
    """Amplitude (V, peak) of the component at ``f_hz`` in each leg's voltage, the largest over the legs.

    A Hann window over the record's time span (so slow, large motion does not leak into
    the line), its coherent gain divided out: a pure ``A sin(2 pi f t)`` gives ``A``.

    Parameters
    ----------
    u_v : (M, m) array
        Voltages (V).
    t_s : (M,) array
        Their times (s); need not be evenly spaced.
    f_hz : float
        The frequency of the line (Hz), e.g. the FDM rate.
    """
    u = np.asarray(u_v, float)
    t = np.asarray(t_s, float)
    if u.ndim != 2 or len(u) < 8 or not f_hz > 0:
        return 0.0
    span = float(t[-1] - t[0])
    if span <= 0:
        return 0.0
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * (t - t[0]) / span)
    x = u - (w @ u) / w.sum()
    ph = np.exp(-2j * np.pi * f_hz * (t - t[0]))
    c = (w * ph) @ x
    return float(np.max(2.0 * np.abs(c) / w.sum()))
