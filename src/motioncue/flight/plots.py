"""Flight plots: what the platform did against what the aircraft did."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


def pyplot():
    """matplotlib's pyplot on the Agg backend (files, no display), imported when a figure is first drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int) -> str:
    """Write ``fig`` to ``path`` at ``dpi`` and close it; the path written."""
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return str(path)


#: samples per line kept for drawing: a min/max envelope of this many buckets (the figures are
#: 1,200 px wide) draws the same picture as the 60,000 control periods of a minute's flight
ENVELOPE_BUCKETS = 1500

#: fixed margins instead of matplotlib's constrained layout (which lays every figure out twice:
#: 5 of the 8 s the five figures took); per figure: (left, right, bottom, top, wspace, hspace)
_MARGINS = {"grid": (0.07, 0.985, 0.07, 0.92, 0.22, 0.12), "wide": (0.06, 0.985, 0.1, 0.92, 0.2, 0.2),
            "stack": (0.06, 0.985, 0.08, 0.94, 0.2, 0.42), "pose": (0.07, 0.985, 0.09, 0.91, 0.3, 0.12)}


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = ENVELOPE_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) thinned for drawing: each of ``buckets`` equal runs of samples keeps its minimum and
    maximum (in time order), and the samples past the last whole run; short series unchanged."""
    n = len(t)
    if n <= 4 * buckets:
        return t, y
    k = n // buckets
    m = k * buckets
    yb = y[:m].reshape(buckets, k)
    base = np.arange(buckets) * k
    idx = np.unique(np.concatenate([base + np.argmin(yb, axis=1), base + np.argmax(yb, axis=1), np.arange(m, n)]))
    return t[idx], y[idx]


def _line(ax, t, y, **kw):
    return ax.plot(*envelope(np.asarray(t), np.asarray(y)), **kw)


def _layout(fig, kind: str) -> None:
    left, right, bottom, top, wspace, hspace = _MARGINS[kind]
    fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top, wspace=wspace, hspace=hspace)


_FORCE_AXES = ["x (fwd)", "y (left)", "z (up)"]
_RATE_AXES = ["roll", "pitch", "yaw"]


@dataclass
class _Figures:
    """What every flight figure is drawn from, and where it goes."""

    plt: object
    out: Path
    res: object
    series: dict
    pl: object
    summary: dict
    control: dict

    @property
    def t(self) -> np.ndarray:
        """The flight's FDM-rate time axis (s)."""
        return self.res.t

    @property
    def name(self) -> str:
        """The scenario's name, for the titles."""
        return self.res.scenario.name

    def save(self, fig, filename: str, kind: str) -> str:
        """Lay the figure out, write it to ``out/filename``, close it; the path written."""
        _layout(fig, kind)
        return save_figure(fig, self.out / filename, 100)


def _pairs_grid(f: _Figures, filename: str, title: str, labels: tuple[str, str], keys: tuple[str, str, str, str],
                ylabels: tuple[list, list], bands: tuple[list, list] | None = None) -> str:
    """A 3 x 2 grid of aircraft-against-simulator pairs: specific force (left, m/s²; series ``keys[0]``
    against ``keys[1]``) and angular rate (right, deg/s; ``keys[2]`` against ``keys[3]``), per axis;
    ``bands``: each panel's +- band (left m/s², right deg/s), grey behind the lines."""
    t, series = f.t, f.series
    fig, axs = f.plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    for c, (ka, ks, scale) in enumerate(((keys[0], keys[1], 1.0), (keys[2], keys[3], np.rad2deg(1.0)))):
        for i in range(3):
            ax = axs[i, c]
            _line(ax, t, series[ka][:, i] * scale, lw=0.8, label=labels[0])
            _line(ax, t, series[ks][:, i] * scale, lw=0.8, label=labels[1])
            if bands is not None:
                ax.axhspan(-bands[c][i], bands[c][i], color="0.85", zorder=0)
            ax.set_ylabel(ylabels[c][i])
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs[2, 0].set_xlabel("time (s)")
    axs[2, 1].set_xlabel("time (s)")
    fig.suptitle(f"{f.name}: {title}")
    return f.save(fig, filename, "grid")


def _cues_figure(f: _Figures) -> str:
    """cues.png: aircraft vs platform (achieved) specific force deviation and angular rate."""
    return _pairs_grid(f, "cues.png", "cues at the pilot's head, cabin axes (x fwd, y left, z up)",
                       ("aircraft", "platform (achieved)"), ("aircraft_df", "sim_df", "aircraft_w", "sim_w"),
                       ([f"f {a} - g e_z (m/s²)" for a in _FORCE_AXES], [f"{a} rate (deg/s)" for a in _RATE_AXES]))


def _perceived_figure(f: _Figures) -> str:
    """perceived.png: the perceived signals, aircraft and simulator, with the thresholds."""
    perc = f.summary["perception"]
    bands = ([perc[f"specific_force_{a}"]["threshold"] for a in "xyz"],
             [np.rad2deg(perc[f"rate_{a}"]["threshold"]) for a in _RATE_AXES])
    ylabels = ([f"otolith {a} (m/s²)" for a in _FORCE_AXES], [f"canal {a} (deg/s)" for a in _RATE_AXES])
    return _pairs_grid(f, "perceived.png", "perceived motion (grey band: perception threshold)",
                       ("aircraft, perceived", "simulator, perceived"),
                       ("perc_ac_f", "perc_sim_f", "perc_ac_w", "perc_sim_w"), ylabels, bands)


def _legs_figure(f: _Figures) -> str:
    """legs.png: leg lengths (plant and target) against the stroke limits."""
    t, res, pl = f.t, f.res, f.pl
    fig, ax = f.plt.subplots(figsize=(12, 5))
    for i in range(6):
        line, = _line(ax, t, res.leg_true[:, i] * 1e3, lw=0.9, label=f"leg {i + 1}")
        _line(ax, t, res.leg_target[:, i] * 1e3, lw=0.6, ls="--", color=line.get_color())
    lo, hi = pl.stroke_bounds(with_margin=False)
    ax.axhline(lo * 1e3, color="r", lw=1.2, label="stroke limits")
    ax.axhline(hi * 1e3, color="r", lw=1.2)
    lo2, hi2 = pl.stroke_bounds(with_margin=True)
    ax.axhspan(lo * 1e3, lo2 * 1e3, color="r", alpha=0.1)
    ax.axhspan(hi2 * 1e3, hi * 1e3, color="r", alpha=0.1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("leg length (mm)")
    ax.set_title(f"{f.name}: leg lengths (solid: plant, dashed: target) against the stroke; "
                 f"max stroke usage {f.summary['max_stroke_usage']:.1%}")
    ax.grid(alpha=0.3)
    ax.legend(ncol=7, fontsize=8)
    return f.save(fig, "legs.png", "wide")


def _voltages_figure(f: _Figures) -> str:
    """voltages.png: every control period's voltages (the control-rate log), and the busiest second."""
    summary = f.summary
    fig, (ax, az) = f.plt.subplots(2, 1, figsize=(12, 6.5), height_ratios=(3, 2))
    tc, uc = f.control["t_s"], f.control["u_v"]
    for i in range(6):
        _line(ax, tc, uc[:, i], lw=0.6, label=f"u{i + 1}")
    vmax = summary.get("voltage_limit_v", 12.0)
    ax.axhline(vmax, color="r")
    ax.axhline(-vmax, color="r")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("motor voltage (V)")
    ax.set_title(f"{f.name}: motor voltages at 1 kHz (limits ±{vmax:g} V); per-period step p99 "
                 f"{summary.get('voltage_step_p99_v', float('nan')):.3f} V, line at the FDM rate "
                 f"{summary.get('fdm_rate_line_v', float('nan')):.2g} V")
    ax.grid(alpha=0.3)
    ax.legend(ncol=6, fontsize=8)
    if len(uc) > 2:
        step = np.abs(np.diff(uc, axis=0)).max(axis=1)
        n = max(1, int(round(1.0 / f.res.T_ctrl)))
        c = int(np.argmax(np.convolve(step, np.ones(n), "same"))) if len(step) >= n else len(step) // 2
        sl = slice(max(0, c - n // 2), min(len(uc), c + n // 2 + 1))
        for i in range(6):
            _line(az, tc[sl], uc[sl, i], lw=0.8, marker=".", ms=1.5)
        az.set_xlabel("time (s)")
        az.set_ylabel("motor voltage (V)")
        az.set_title("the second with the largest voltage steps, every period", fontsize=9)
        az.grid(alpha=0.3)
    return f.save(fig, "voltages.png", "stack")


def _pose_figure(f: _Figures) -> str:
    """pose.png: the washout's pose request against the clamped command and the achieved pose."""
    t, res = f.t, f.res
    fig, axs = f.plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    names = ["x (mm)", "y (mm)", "z (mm)", "roll (deg)", "pitch (deg)", "yaw (deg)"]
    scale = [1e3, 1e3, 1e3, 180 / np.pi, 180 / np.pi, 180 / np.pi]
    for i in range(6):
        ax = axs.flat[i]
        _line(ax, t, res.pose_req[:, i] * scale[i], lw=0.8, label="washout request")
        _line(ax, t, res.pose_cmd[:, i] * scale[i], lw=0.8, label="after clamp")
        _line(ax, t, (f.series["sim_poses_abs"][:, i] - f.pl.neutral_abs[i]) * scale[i], lw=0.8, label="achieved")
        ax.set_ylabel(names[i])
        ax.grid(alpha=0.3)
    axs.flat[0].legend(fontsize=8)
    for ax in axs[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{f.name}: platform pose offset from neutral (platform frame); clamp events {f.summary['clamp_events']}")
    return f.save(fig, "pose.png", "pose")


def flight_plots(out: Path, res, series: dict, pl, summary: dict, control: dict | None = None) -> list[str]:
    """cues.png, perceived.png, legs.png, voltages.png, pose.png in ``out``.

    ``control``: the control-rate log (flight.controllog: ``t_s``, ``u_v``, ...) the voltage
    plot is drawn from; default: the flight's own 1 kHz arrays.
    """
    from motioncue.flight import controllog

    plt = pyplot()
    control = controllog.data_of(res) if control is None else control
    f = _Figures(plt, out, res, series, pl, summary, control)
    return [draw(f) for draw in (_cues_figure, _perceived_figure, _legs_figure, _voltages_figure, _pose_figure)]
