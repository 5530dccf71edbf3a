"""Forward selection of missing effects: the one search loop of the diagnosis.

Every engine front end (a plant of the plant protocol in `analysis.diagnose`, a bring-your-own model in
`byom.diagnose`) supplies how ONE stage is searched — fit every remaining candidate on top of the effects
named so far, validate it on held-out data, let its decision policy name at most one — and this loop does
the rest, the same for all: search, and while the last stage named an effect, the model still misses the data
beyond the noise and fewer than `max_effects` are named, search again with the named effects in the model.
The stage that names nothing ends the search and is kept, so the report can say why the search stopped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Generic, Optional, Sequence, TypeVar

__all__ = ["Selection", "forward_selection"]

S = TypeVar("S")


@dataclass
class Selection(Generic[S]):
    """The stages that each named one effect, in order, and the stage that stopped the search (if searched)."""

    named: list[S] = field(default_factory=list)
    stopped_by: Optional[S] = None  # the last stage searched, which named nothing
    reason: str = ""  # why the search ended


def forward_selection(
    search: Callable[[Sequence[S]], Optional[S]],
    names_effect: Callable[[S], bool],
    misses_beyond_noise: Callable[[S], bool],
    max_effects: int,
) -> Selection[S]:
    """Search stage after stage. `search(named)` searches one stage on top of the stages already `named`
    (empty: the base model) and returns it, or None when no candidate is left to try; `names_effect(stage)`
    says whether that stage named an effect; `misses_beyond_noise(stage)` whether the model with every effect
    named up to it still misses the data beyond the noise (worth another stage)."""
    out: Selection[S] = Selection()
    while len(out.named) < max_effects:
        if out.named and not misses_beyond_noise(out.named[-1]):
            out.reason = "the model with the named effects fits within the noise"
            return out
        stage = search(out.named)
        if stage is None:
            out.reason = "no candidate left to try"
            return out
        if not names_effect(stage):
            out.stopped_by = stage
            out.reason = "no candidate passed the decision policy"
            return out
        out.named.append(stage)
    out.reason = f"{max_effects} effects named (the most searched for)"
    return out
