"""A bring-your-own model on the package's one fitting path.

`analysis.calibrate` fits every plant through a `Simulator`: logs (the judged output as measured) and the
simulated output of many candidate `Model`s (plant values + effects {id: values}) on them. This module is
that simulator for a user's `BaseModel` with the generic signal effects of `byom.effects`: each "log" is a
sample mask over the one recording (the fit samples, the validation samples), and a simulation is the free
run of the WHOLE record from its first sample (base model, input effects before it, output effects after it,
in the model's effect order), read at the mask's samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..analysis.batchsim import Model
from ..errors import ConfigError, SimulationError
from .effects import Effect
from .model import BaseModel

if TYPE_CHECKING:
    from .fit import Dataset

__all__ = ["Segment", "ModelSimulator", "apply_chain"]


@dataclass(frozen=True)
class Segment:
    """The samples of a recording that one mask selects, as the fitting path's log."""

    name: str
    mask: np.ndarray
    p_meas: np.ndarray  # the measured output at those samples

    @property
    def n(self) -> int:
        return int(self.p_meas.size)

    @property
    def span(self) -> float:
        span = float(np.ptp(self.p_meas)) if self.p_meas.size else 0.0
        return span if span > 0 else 1.0


def apply_chain(
    model: BaseModel,
    effects: Sequence[Effect],
    base_values: Mapping[str, float],
    effect_values: Sequence[Mapping[str, float]],
    t: np.ndarray,
    u: np.ndarray,
) -> np.ndarray:
    """Free-run output: input effects in list order, then the model, then output effects in list order."""
    if len(effects) != len(effect_values):
        raise ConfigError(f"{len(effects)} effects but {len(effect_values)} value sets")
    u_eff = np.array(u, dtype=np.float64, copy=True)
    for eff, vals in zip(effects, effect_values):  # the one effect interface: identity where it does not act
        if u_eff.ndim == 1:
            u_eff = eff.transform_input(vals, t, u_eff)
        else:  # effects act on the first input channel
            u_eff[:, 0] = eff.transform_input(vals, t, u_eff[:, 0])
    y = model.simulate(base_values, t, u_eff)
    for eff, vals in zip(effects, effect_values):
        y = eff.transform_output(vals, t, y)
    return y


class ModelSimulator:
    """`analysis.calibrate.Simulator` for a `BaseModel` on one `Dataset`, one log per named sample mask."""

    def __init__(self, model: BaseModel, effects: Sequence[Effect], data: "Dataset", masks: Mapping[str, np.ndarray]):
        self.model = model
        self.data = data
        self.effects = {e.id: e for e in effects}
        self.logs = [Segment(name, np.asarray(m, dtype=bool), data.y[np.asarray(m, dtype=bool)]) for name, m in masks.items()]
        self.n_sims = 0  # free runs of the whole record so far

    def simulate(self, m: Model) -> np.ndarray:
        """The whole record's free-run output of base values + effects (in `m.effects` order)."""
        unknown = [i for i in m.effects if i not in self.effects]
        if unknown:
            raise ConfigError(f"model {self.model.name}: effects {unknown} are not among the simulator's")
        chain = [self.effects[i] for i in m.effects]
        values = {**self.model.values(), **{k: float(v) for k, v in m.params.items()}}
        return apply_chain(self.model, chain, values, [m.effects[i] for i in m.effects], self.data.t, self.data.u)

    def run(self, models: Sequence[Model], log_indices: Sequence[int] | None = None) -> list[list[np.ndarray | None]]:
        idx = list(range(len(self.logs))) if log_indices is None else list(log_indices)
        out: list[list[np.ndarray | None]] = []
        for m in models:
            try:
                y: np.ndarray | None = self.simulate(m)
            except SimulationError:  # the fitting path penalises a failed run; the optimiser backs off
                y = None
            self.n_sims += 1
            out.append([None if y is None else y[self.logs[i].mask] for i in idx])
        return out
