"""Plots (matplotlib, Agg backend: no screen needed). Pressures in bar, currents in mA on the axes."""
from __future__ import annotations

import numpy as np

__all__ = ["plot_simulation"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_simulation(path: str, t: np.ndarray, sim: dict[str, np.ndarray], current_cmd: np.ndarray,
                    measured: np.ndarray | None = None, title: str = "") -> None:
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
