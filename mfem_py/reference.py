"""Experimental references and the comparison of a run with the one that matches its case.

A reference applies to a case only when the geometry matches the
experiment: Martin & Moyce (1952) and Koshizuka & Oka (1996) for a dam-break
column twice as high as wide (``n² = 2``), Lobovský et al. (2014) for their
tank (H = 0.3 m, column 0.6 m long, tank 1.61 m). Any other case gets
:data:`NO_REFERENCE`, never the wrong table.
"""
from __future__ import annotations

import numpy as np

__all__ = ["compare_with_experiment", "reference_for", "DamBreakReference",
           "LobovskyReference", "NO_REFERENCE", "window_medians", "first_rise",
           "LOBOVSKY_WINDOWS"]

#: What a case without matching experimental data reports.
NO_REFERENCE = "no reference data for this geometry"

#: Sensor 1's first rise: the first time p/(ρgH) exceeds this.
RISE_LEVEL = 0.5

#: Lobovský sensor-1 windows (T) and the experiment's medians of p/(ρgH) there.
LOBOVSKY_WINDOWS = ((2.5, 2.7), (2.7, 3.0), (3.0, 3.5), (3.5, 4.0), (4.0, 5.0), (5.0, 6.0))


def compare_with_experiment(T, Z, tau=None, H=None, T_max=3.0):
    """Deviation of a simulated front (and height) from Martin & Moyce (a = 2.25 in, n² = 2).

    The simulated curves are interpolated linearly at the experimental
    times ``0 < T <= T_max`` (Table 2) and ``τ`` within the run (Table 6).

    Returns
    -------
    dict
        ``front_max_lead`` (largest ``Z_sim − Z_exp``), ``front_max_trail``
        (largest ``Z_exp − Z_sim``), ``front_rms``, the same for the height
        (``height_*``), and the number of points used.
    """
    from .data import load_martin_moyce_front, load_martin_moyce_height
    Te, Ze = load_martin_moyce_front()
    sel = (Te > 0) & (Te <= min(T_max, np.max(T)))
    d = np.interp(Te[sel], T, Z) - Ze[sel]
    out = {"front_points": int(sel.sum()),
           "front_max_lead": float(d.max()) if d.size else float("nan"),
           "front_max_trail": float((-d).max()) if d.size else float("nan"),
           "front_rms": float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")}
    if tau is not None:
        te, He = load_martin_moyce_height()
        sel = (te > 0) & (te <= np.max(tau))
        dh = np.interp(te[sel], tau, H) - He[sel]
        out.update({"height_points": int(sel.sum()),
                    "height_max_dev": float(np.abs(dh).max()) if dh.size else float("nan"),
                    "height_rms": float(np.sqrt(np.mean(dh ** 2))) if dh.size else float("nan")})
    return out


def first_rise(T, P, level=RISE_LEVEL):
    """The first ``T`` at which ``P`` (p/(ρgH)) exceeds ``level``; NaN if it never does."""
    above = np.asarray(P, float) > level
    return float(np.asarray(T, float)[np.argmax(above)]) if above.any() else float("nan")


def window_medians(T, P, windows=LOBOVSKY_WINDOWS):
    """Median of ``P`` over each window ``[T0, T1]`` of ``T`` (NaN for an empty window)."""
    T, P = np.asarray(T, float), np.asarray(P, float)
    out = []
    for a, b in windows:
        m = (T >= a) & (T <= b)
        out.append(float(np.median(P[m])) if m.any() else float("nan"))
    return out


class DamBreakReference:
    """Martin & Moyce (front, residual height) and Koshizuka & Oka (front), n² = 2."""

    name = "Martin & Moyce (1952), Koshizuka & Oka (1996)"

    def compare(self, series, T_max=3.0):
        """Front and height deviation over ``T <= T_max`` (series from ``T = 0``)."""
        s = {k: np.asarray(v, float) for k, v in series.items()}
        return compare_with_experiment(s["T"], s["Z"], s["tau"], s["H"], T_max=T_max)

    def plot(self, out, series, label):
        """``front.png``: Z(T) and H(τ) against the experiments; returns the path."""
        from matplotlib.figure import Figure
        from .plot import plot_front_comparison, save_figure
        s = {k: np.asarray(v, float) for k, v in series.items()}
        fig = Figure(figsize=(11, 4.2))
        ax = fig.subplots(1, 2)
        plot_front_comparison(ax[0], {label: (s["T"], s["Z"])}, kind="front", xlim=(0, 3.5))
        plot_front_comparison(ax[1], {label: (s["tau"], s["H"])}, kind="height")
        fig.tight_layout()
        return save_figure(fig, out / "front.png")


class LobovskyReference:
    """Lobovský et al. (2014): sensor-1 pressure and the H1/H3 water levels."""

    name = "Lobovsky et al. (2014)"

    def __init__(self, rho_g_H, tscale, sensor="p_sensor1"):
        self.rho_g_H, self.tscale, self.sensor = rho_g_H, tscale, sensor

    def compare(self, series, probes):
        """First rise, window medians of sensor 1 and the RMS level deviations (T <= 6)."""
        from .data import load_lobovsky_level, load_lobovsky_pressure
        Te, Pe, _ = load_lobovsky_pressure()
        out = {}
        if self.sensor in probes:
            T = np.asarray(probes["t"], float) * self.tscale
            P = np.asarray(probes[self.sensor], float) / self.rho_g_H
            out["first_rise_T"] = first_rise(T, P)
            out["first_rise_T_exp"] = first_rise(Te, Pe)
            out["sensor1_medians"] = window_medians(T, P)
            out["sensor1_medians_exp"] = window_medians(Te, Pe)
        for g in ("H1", "H3"):
            if g in series:
                Tg, Wg = load_lobovsky_level(g)
                T = np.asarray(series["T"], float)
                sel = (Tg <= min(6.0, T.max())) & (Tg >= T.min())
                d = np.interp(Tg[sel], T, np.asarray(series[g], float)) - Wg[sel]
                out[f"level_{g}_rms"] = float(np.sqrt(np.mean(d ** 2))) if d.size else \
                    float("nan")
        return out

    def plot(self, out, series, probes, label):
        """``pressure.png`` and ``levels.png`` against the experiment; returns the paths."""
        from matplotlib.figure import Figure
        from .data import load_lobovsky_level, load_lobovsky_pressure
        from .plot import save_figure
        paths = {}
        if self.sensor in probes:
            Te, Pe, _ = load_lobovsky_pressure()
            fig = Figure(figsize=(8, 3.6))
            ax = fig.subplots()
            ax.plot(Te, Pe, color="0.5", lw=0.8, label="experiment (Lobovsky et al. 2014)")
            ax.plot(np.asarray(probes["t"]) * self.tscale,
                    np.asarray(probes[self.sensor]) / self.rho_g_H, lw=1.0, label=label)
            ax.set_xlabel(r"$T = t\sqrt{g/H}$")
            ax.set_ylabel(r"$p/\rho g H$ at sensor 1")
            ax.set_xlim(0, max(float(np.max(probes["t"])) * self.tscale, 1.0))
            # the plateau after the impact is what the experiment resolves: a raw impact
            # spike tens of rho g H high is clipped, with its peak written in the corner
            p = np.asarray(probes[self.sensor]) / self.rho_g_H
            top = max(4.0, 1.5 * float(np.max(Pe)))
            if p.size and np.nanmax(p) > top:
                ax.set_ylim(-1.0, top)
                ax.text(0.01, 0.95, f"raw peak {np.nanmax(p):.1f} (clipped)",
                        transform=ax.transAxes, fontsize=8, va="top")
            ax.legend(loc="upper right", fontsize=8)
            fig.tight_layout()
            paths["pressure_plot"] = save_figure(fig, out / "pressure.png")
        gauges = [g for g in ("H1", "H3") if g in series]
        if gauges:
            fig = Figure(figsize=(5 * len(gauges), 3.6))
            axs = fig.subplots(1, len(gauges), squeeze=False)
            for ax, g in zip(axs[0], gauges):
                Tg, Wg = load_lobovsky_level(g)
                ax.plot(Tg, Wg, color="0.5", lw=0.8, label="experiment")
                ax.plot(series["T"], series[g], lw=1.0, label=label)
                ax.set_xlabel(r"$T = t\sqrt{g/H}$")
                ax.set_ylabel(f"level / H at {g}")
                ax.legend(fontsize=8)
            fig.tight_layout()
            paths["levels_plot"] = save_figure(fig, out / "levels.png")
        return paths


def reference_for(case):
    """The reference that matches ``case`` (its ``kind`` and geometry), or ``None``."""
    g = case.geometry
    if case.kind == "dam-break" and abs(g["column_height"] / g["column_width"] - 2.0) < 1e-9 \
            and not _is_lobovsky(g):
        return DamBreakReference()
    if case.kind == "dam-break" and _is_lobovsky(g):
        H = g["column_height"]
        rho, grav = case.fluid.density, float(np.linalg.norm(case.fluid.gravity))
        return LobovskyReference(rho * grav * H, np.sqrt(grav / H))
    return None


def _is_lobovsky(g):
    return all(abs(g.get(k, np.nan) - v) < 1e-9 for k, v in
               (("column_height", 0.3), ("column_width", 0.6), ("tank_width", 1.61)))
