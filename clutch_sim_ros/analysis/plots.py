"""Plots (matplotlib, Agg backend: no screen needed). Pressures in bar, currents in mA on the axes."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_simulation", "plot_comparison", "plot_signals"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_simulation(
    path: str,
    t: np.ndarray,
    sim: dict[str, np.ndarray],
    current_cmd: np.ndarray,
    measured: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Clutch/reduced pressure (+ measured), spool and piston travel, current: three stacked panels."""
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 1.6, 1.4]})
    if measured is not None:
        ax[0].plot(t, measured / 1e5, color="0.55", lw=1.0, label="measured p_clutch")
    ax[0].plot(t, sim["p_clutch_Pa"] / 1e5, color="C0", lw=1.6, label="simulated p_clutch")
    if "p_reduced_Pa" in sim and np.max(np.abs(sim["p_reduced_Pa"] - sim["p_clutch_Pa"])) > 1.0:
        ax[0].plot(t, sim["p_reduced_Pa"] / 1e5, color="C2", lw=1.0, ls="--", label="simulated p_reduced")
    ax[0].set_ylabel("pressure [bar]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].plot(t, sim["x_spool_m"] * 1e3, color="C1", label="spool x [mm]")
    ax[1].plot(t, sim["x_piston_m"] * 1e3, color="C3", label="piston x_p [mm]")
    ax[1].set_ylabel("travel [mm]")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[1].grid(alpha=0.3)
    ax[2].plot(t, current_cmd * 1e3, color="k", lw=1.0, label="command")
    ax[2].plot(t, sim["current_A"] * 1e3, color="C4", lw=1.0, ls="--", label="filtered coil current")
    ax[2].set_ylabel("current [mA]")
    ax[2].set_xlabel("time [s]")
    ax[2].legend(loc="upper right", fontsize=8)
    ax[2].grid(alpha=0.3)
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


_DISPLAY = {"Pa": ("bar", 1e-5), "m": ("mm", 1e3), "A": ("mA", 1e3), "m^3/s": ("l/min", 6e4), "m/s": ("mm/s", 1e3)}


def plot_signals(
    path: str,
    t: np.ndarray,
    inputs: dict[str, tuple[str, np.ndarray]],
    outputs: dict[str, tuple[str, np.ndarray]],
    measured: dict[str, np.ndarray] | None = None,
    title: str = "",
) -> None:
    """Any plant: one panel per unit (outputs, then inputs), engineering units on the axes (bar, mm, mA)."""
    plt = _plt()
    groups: dict[str, list[tuple[str, np.ndarray, bool]]] = {}
    for name, (unit, y) in outputs.items():
        groups.setdefault(unit, []).append((name, y, False))
    for name, (unit, y) in inputs.items():
        groups.setdefault("in:" + unit, []).append((name, y, True))
    fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.2 + 1.8 * len(groups)), sharex=True, squeeze=False)
    for ax, (key, series) in zip(axes[:, 0], groups.items()):
        unit = key.split(":", 1)[-1]
        shown, fac = _DISPLAY.get(unit, (unit, 1.0))
        for k, (name, y, is_input) in enumerate(series):
            if measured and name in measured:
                ax.plot(t, measured[name] * fac, color="0.6", lw=1.0, label=f"measured {name}")
            ax.plot(
                t, y * fac, lw=1.0 if is_input else 1.4, ls="-" if not is_input else "--", color=f"C{k}", label=name
            )
        ax.set_ylabel(f"[{shown}]")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


_PHASE_COLOURS = {
    "rest": "#ffffff",
    "fill": "#dbe9f6",
    "stroke": "#fde4c8",
    "engagement": "#f8d0d0",
    "hold": "#e1f2dc",
    "release": "#ece0f4",
}


def plot_comparison(
    path: str,
    t: np.ndarray,
    measured: np.ndarray,
    sims: dict[str, np.ndarray],
    phase_segments: list[tuple[str, int, int]] | None = None,
    title: str = "",
    residuals: list[str] | None = None,
    noise_sigma: float | None = None,
) -> None:
    """Measured vs simulated pressure(s) and the residual(s), clutch phases shaded (for compare/diagnose)."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 1.6]})
    seen = set()
    for name, a, b in phase_segments or []:
        if name == "rest" or b <= a:
            continue
        for axis in ax:
            axis.axvspan(
                t[a],
                t[min(b, t.size - 1)],
                color=_PHASE_COLOURS.get(name, "#eeeeee"),
                lw=0,
                label=name if (axis is ax[0] and name not in seen) else None,
            )
        seen.add(name)
    ax[0].plot(t, measured / 1e5, color="0.2", lw=0.8, label="measured", zorder=5)
    styles = ["C0", "C3", "C2", "C1"]
    for k, (name, p) in enumerate(sims.items()):
        ax[0].plot(t, p / 1e5, color=styles[k % len(styles)], lw=1.3, label=name)
        if residuals is None or name in residuals:
            ax[1].plot(t, (measured - p) / 1e5, color=styles[k % len(styles)], lw=0.9, label=f"residual ({name})")
    if noise_sigma:
        for sgn in (-3, 3):
            ax[1].axhline(sgn * noise_sigma / 1e5, color="k", ls=":", lw=0.8)
    ax[0].set_ylabel("clutch pressure [bar]")
    ax[0].legend(loc="upper right", fontsize=7, ncol=2)
    ax[0].grid(alpha=0.3)
    ax[1].set_ylabel("measured - sim [bar]")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(loc="upper right", fontsize=7)
    ax[1].grid(alpha=0.3)
    if title:
        ax[0].set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
