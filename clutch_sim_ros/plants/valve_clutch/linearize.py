"""Linearisation of the nonlinear core at a steady operating point: the state-space model of seeds 001/003.

    lin = linearize(config, current=0.63, supply=1e6)
    lin.A["charging"], lin.B["charging"], lin.C, lin.D, lin.eigenvalues("charging")

States z = (i_f, x, v, p_c, p_d, p_r) (the plant reference's six, with the clutch pressure itself as the
sixth state), inputs u = (i_cmd, p_s), outputs (p_clutch, x_spool). The operating point is the steady
state the kernel's `equilibrate` finds for the constant input; A is the kernel's analytic Jacobian
(`kernel.rhs_pressure_form_side`), B the exact input derivatives. Seed 001 switches between a charging and
a discharging model by the sign of the spool displacement; at the steady point the spool sits at the
zero-lap edge x ~ 0, so both one-sided linearisations are returned:

* charging (x -> 0+): the supply edge meters, dQ/dx = w dq_s/dA; the supply-side conductance is that of
  the supply edge at x0 (area w max(x0, 0) + A_leak);
* discharging (x -> 0-): the tank edge meters, dQ/dx = w dq_t/dA; the supply edge is closed, so p_s only
  acts through the edge leakage A_leak of the plant reference (N7) — that leakage is the only reason the
  discharging B has a non-zero supply entry (seed 001 has none because it has no leakage).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...core.params import ModelConfig
from ...core.plant import Plant
from . import kernel as K

__all__ = ["LinearModel", "linearize", "operating_point", "STATE_NAMES", "INPUT_NAMES", "OUTPUT_NAMES", "PHASES"]

STATE_NAMES = ("i_f", "x", "v", "p_c", "p_d", "p_r")
STATE_UNITS = ("A", "m", "m/s", "Pa", "Pa", "Pa")
INPUT_NAMES = ("i_cmd", "p_s")
OUTPUT_NAMES = ("p_clutch", "x_spool")
PHASES = ("charging", "discharging")
_SIDE = {"charging": 1, "discharging": -1}


@dataclass
class LinearModel:
    """dz/dt = A z + B u, y = C z + D u in deviations from the operating point (z0, u0)."""

    current: float
    supply: float
    z0: np.ndarray
    A: dict[str, np.ndarray]
    B: dict[str, np.ndarray]
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...] = field(default=STATE_NAMES)
    input_names: tuple[str, ...] = field(default=INPUT_NAMES)
    output_names: tuple[str, ...] = field(default=OUTPUT_NAMES)

    def eigenvalues(self, phase: str = "charging") -> np.ndarray:
        """Eigenvalues of A [1/s], fastest first."""
        ev = np.linalg.eigvals(self.A[phase])
        return ev[np.argsort(-np.abs(ev))]

    def modes(self, phase: str = "charging") -> list[dict[str, float]]:
        """One entry per real pole or complex pair: break frequency (rad/s, Hz), time constant, damping."""
        out = []
        for lam in self.eigenvalues(phase):
            if lam.imag < 0:
                continue  # report each complex pair once
            wn = abs(lam)
            out.append(
                {
                    "re": float(lam.real),
                    "im": float(lam.imag),
                    "omega_rad_s": float(wn),
                    "f_hz": float(wn / (2 * math.pi)),
                    "tau_s": float(-1.0 / lam.real) if lam.real != 0 else math.inf,
                    "zeta": float(-lam.real / wn) if wn > 0 else 1.0,
                }
            )
        return out

    def step_response(self, phase: str, t: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Output deviations y(t) (len(t) x 2) for a constant input step du applied at t[0] (exact ZOH)."""
        from scipy.linalg import expm

        A, B = self.A[phase], self.B[phase]
        n, m = A.shape[0], B.shape[1]
        dt = np.diff(t)
        if dt.size and not np.allclose(dt, dt[0], rtol=1e-9, atol=1e-12):
            raise ValueError("step_response needs equally spaced time stamps")
        h = float(dt[0]) if dt.size else 0.0
        big = np.zeros((n + m, n + m))
        big[:n, :n] = A * h
        big[:n, n:] = B * h
        e = expm(big)
        phi, gam = e[:n, :n], e[:n, n:]
        z = np.zeros(n)
        du = np.asarray(du, dtype=float)
        y = np.empty((t.size, self.C.shape[0]))
        for k in range(t.size):
            y[k] = self.C @ z + self.D @ du
            z = phi @ z + gam @ du
        return y

    def to_dict(self) -> dict:
        return {
            "operating_point": {
                "current_A": self.current,
                "supply_Pa": self.supply,
                "z0": dict(zip(self.state_names, map(float, self.z0))),
            },
            "states": list(self.state_names),
            "inputs": list(self.input_names),
            "outputs": list(self.output_names),
            "A": {p: self.A[p].tolist() for p in PHASES},
            "B": {p: self.B[p].tolist() for p in PHASES},
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "eigenvalues": {p: [[float(v.real), float(v.imag)] for v in self.eigenvalues(p)] for p in PHASES},
            "modes": {p: self.modes(p) for p in PHASES},
        }


def _plant(config: ModelConfig | Plant) -> Plant:
    plant = config if isinstance(config, Plant) else Plant(config)
    if plant.aug[[K.AUG_I_LINE, K.AUG_R_SUP, K.AUG_F_SEAL]].any():
        raise ValueError("linearize covers the six-state plant only (no line/supply/seal effects)")
    return plant


def operating_point(config: ModelConfig | Plant, current: float, supply: float | None = None) -> np.ndarray:
    """Steady state (the reference's six states, p_r last) at constant current and supply."""
    plant = _plant(config)
    ps = float(plant.P[K.P_S_NOM] if supply is None else supply)
    y = plant.steady_state([float(current), ps])
    pr = K.clutch_pressure(plant.P, plant.aug, y[K.IX_VOL], 0.0, 0.0)
    return np.array([y[K.IX_I], y[K.IX_X], y[K.IX_V], y[K.IX_PC], y[K.IX_PD], pr])


def linearize(config: ModelConfig | Plant, current: float, supply: float | None = None) -> LinearModel:
    """Charging and discharging linear models at the steady point of (current, supply)."""
    if not (math.isfinite(current) and 0.0 <= current <= 5.0):
        raise ValueError(f"--current must be within 0..5 A, got {current}")
    plant = _plant(config)
    P, aug = plant.P, plant.aug
    ps = float(P[K.P_S_NOM] if supply is None else supply)
    if not (math.isfinite(ps) and 0.0 < ps <= 1e8):
        raise ValueError(f"supply pressure must be within 0..1e8 Pa, got {ps}")
    z0 = operating_point(plant, current, ps)
    x0, pr0 = z0[1], z0[5]
    f6 = np.zeros(6)
    c_cl = K.clutch_compliance(P, aug, pr0, 0.0)[0]
    A, B = {}, {}
    for phase in PHASES:
        J6 = np.zeros((6, 6))
        K.rhs_pressure_form_side(P, aug, z0, float(current), ps, f6, J6, _SIDE[phase])
        A[phase] = J6
        b = np.zeros((6, 2))
        b[0, 0] = 1.0 / P[K.TAU_F]  # N1: di_f/dt = (i_cmd - i_f) / tau_f
        # supply edge area on this phase's branch: open edge in charging, leakage only in discharging
        a_s = (P[K.W] * max(x0, 0.0) if phase == "charging" else 0.0) + P[K.A_LEAK]
        _, dqs_ddp, _ = K.orifice_flow(P, a_s, ps - pr0)
        b[5, 1] = dqs_ddp / c_cl  # N9-N11: dp_r/dt = (Q_s(p_s - p_r) - ...) / C_cl
        B[phase] = b
    C = np.zeros((2, 6))
    C[0, 5] = 1.0
    C[1, 1] = 1.0
    return LinearModel(current=float(current), supply=ps, z0=z0, A=A, B=B, C=C, D=np.zeros((2, 2)))


def format_report(lin: LinearModel) -> str:
    """Human-readable matrices, eigenvalues, break frequencies and time constants."""

    def mat(name: str, m: np.ndarray, rows: tuple[str, ...], cols: tuple[str, ...]) -> list[str]:
        w = 12
        lines = [f"{name} =", " " * 10 + "".join(f"{c:>{w}}" for c in cols)]
        for rn, row in zip(rows, m):
            lines.append(f"  {rn:<8}" + "".join(f"{v:>{w}.4g}" for v in row))
        return lines

    out = [
        f"operating point: i_cmd = {lin.current:.4g} A, p_s = {lin.supply:.6g} Pa",
        "  z0: " + ", ".join(f"{n} = {v:.6g} {u}" for n, v, u in zip(lin.state_names, lin.z0, STATE_UNITS)),
        "states z = ("
        + ", ".join(lin.state_names)
        + "), inputs u = ("
        + ", ".join(lin.input_names)
        + "), outputs y = ("
        + ", ".join(lin.output_names)
        + "); SI units, deviations from the operating point",
        "",
    ]
    for phase in PHASES:
        out.append(
            f"--- {phase} phase ({'x -> 0+, supply edge meters' if phase == 'charging' else 'x -> 0-, tank edge meters'}) ---"
        )
        out += mat("A", lin.A[phase], lin.state_names, lin.state_names)
        out += mat("B", lin.B[phase], lin.state_names, lin.input_names)
        out.append(
            "eigenvalues [1/s]: "
            + ", ".join(
                f"{v.real:.4g}{v.imag:+.4g}j" if abs(v.imag) > 0 else f"{v.real:.4g}" for v in lin.eigenvalues(phase)
            )
        )
        out.append(f"  {'omega [rad/s]':>14} {'f [Hz]':>10} {'tau [ms]':>10} {'zeta':>6}")
        for m in lin.modes(phase):
            out.append(f"  {m['omega_rad_s']:>14.4g} {m['f_hz']:>10.4g} {1e3 * m['tau_s']:>10.4g} {m['zeta']:>6.3f}")
        out.append("")
    out += mat("C", lin.C, lin.output_names, lin.state_names)
    out += mat("D", lin.D, lin.output_names, lin.input_names)
    return "\n".join(out)
