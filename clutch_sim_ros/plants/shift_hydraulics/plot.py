"""Pictures like seed 002's Figures 15-19: for each clutch-to-clutch shift found in a result, the off-going and
on-coming clutch pressures and the line pressure, in psi."""

from __future__ import annotations

import numpy as np

from .params import PSI
from .schedule import CLUTCHES


def find_shifts(
    t: np.ndarray, pressures: dict[str, np.ndarray], line: np.ndarray, window: float = 1.5
) -> list[tuple[str, str, float]]:
    """(off-going, on-coming, time) of each shift: a clutch crossing half the line pressure downwards paired
    with another crossing it upwards within `window` seconds."""
    ups: list[tuple[float, str]] = []
    downs: list[tuple[float, str]] = []
    for c, p in pressures.items():
        above = p > 0.5 * line
        for k in np.nonzero(np.diff(above.astype(np.int8)))[0]:
            (ups if above[k + 1] else downs).append((float(t[k + 1]), c))
    shifts = []
    for tu, con in sorted(ups):
        near = [(abs(td - tu), coff, td) for td, coff in downs if coff != con and abs(td - tu) <= window]
        if near:
            _, coff, td = min(near)
            shifts.append((coff, con, min(tu, td)))
    return shifts


def plot_shift(result, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(result.t)
    line = np.asarray(result["p_line"])
    pressures = {c: np.asarray(result[f"p_{c}"]) for c in CLUTCHES}
    pairs: list[tuple[str, ...]] = []
    for off, on, _ in find_shifts(t, pressures, line):
        if (off, on) not in pairs:
            pairs.append((off, on))
    if not pairs:  # no shift: every clutch in one panel
        pairs = [tuple(CLUTCHES)]
    fig, axes = plt.subplots(len(pairs), 1, figsize=(8.0, 2.6 * len(pairs) + 0.6), sharex=True, squeeze=False)
    for ax, pair in zip(axes[:, 0], pairs):
        ax.plot(t, line / PSI, color="0.6", lw=1.0, ls="--", label="line pressure")
        for c in pair:
            ax.plot(t, pressures[c] / PSI, lw=1.4, label=f"{c} clutch")
        ax.set_ylabel("pressure [psi]")
        ax.set_title(" / ".join(pair) + (" (off-going / on-coming)" if len(pair) == 2 else ""), fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
