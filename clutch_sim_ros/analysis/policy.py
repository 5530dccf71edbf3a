"""Decision policies of the diagnosis: when is a missing effect named, when is the answer `unexplained`?

The search (calibrate, fit every candidate, validate) is the same for every model; what counts as evidence
depends on the data the engine is given, so it is an explicit object the caller may replace:

* `EvidencePolicy` (plants, several logs validated leave-one-log-out): errors in noise sigmas above the
  noise floor, a held-out gain of the excess error power, and an in-sample BIC;
* `RelativeGainPolicy` (bring-your-own models, one recording with fit / validation masks): a relative gain
  of the validation RMSE, a lower BIC and a validation error that still stands above the noise.

Both answer the same three questions: is there anything to look for (`worth_searching`), does this
candidate explain it (`names`), and, with nothing named, does the residual still stand out
(`stands_out`: the verdict `unexplained` rather than `none`).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["EvidencePolicy", "RelativeGainPolicy"]


@dataclass(frozen=True)
class EvidencePolicy:
    """The plants' rule. Errors are RMS excesses above the noise (NRMSE units) and `*_sigma` thresholds are in
    noise sigmas; `gain` is the share of the base's held-out excess error power a candidate removes."""

    min_excess: float = 0.5  # held-out base excess above the noise needed to look for physics
    name_sigma: float = 2.0  # an effect is named only where the residual stands this far out in-sample
    next_sigma: float = 1.5  # ... a further one, once an effect is named, where what it leaves stands this far out
    next_min_gain: float = 0.5  # ... and, below name_sigma, only if it removes at least half of what is left
    weak_sigma: float = 1.0  # a first effect between this and name_sigma: named only on decisive evidence ...
    weak_min_gain: float = 0.75  # ... removing three quarters of the held-out excess with dBIC < strong_dbic
    min_gain: float = 0.25  # the winner removes >= 25 % of the base's held-out excess ...
    min_dbic: float = -2.0  # ... and improves the penalised in-sample fit (BIC) by at least 2
    strong_dbic: float = -10.0  # or: very strong in-sample evidence (Kass & Raftery: dBIC beyond 10) ...
    min_gain_strong: float = 0.10  # ... that the held-out logs confirm with a smaller gain
    unexplained_sigma: float = 2.0  # nothing named while the base error stands this far out: `unexplained`
    rival_ratio: float = 1.4  # a base beyond its ranges within this factor of the effect's held-out excess: caveat
    rival_veto_ratio: float = 1.0  # ... and below this factor (it reaches the held-out logs better): not named
    strength_lr: float = 3.841458820694124  # chi-square(1) 95 % quantile: the profile-likelihood test of the off value
    min_total_gain: float = 0.5  # the named effects together remove at least half the base's held-out excess ...
    other_first_sigma: float = 5.0  # a greedy answer leaving this much unexplained held out: try other first effects
    other_first_ratio: float = 1.3  # ... those whose held-out NRMSE in stage 1 came within this factor of the best
    other_first_top: int = 2  # ... at most this many
    other_first_effects: int = 2  # ... each order searched for at most this many effects (a bounded cost per order)

    def worth_searching(self, excess_fit: float, noise_fit: float, later: bool = False) -> bool:
        """The model's in-sample error stands far enough out of the noise for an effect to be named; `later`:
        a further effect on top of those already named. The first gate guards a rig with nothing missing
        against a base that is merely imperfect; once one effect is named that question is answered, and
        the further candidate must still pass every held-out test and the answer as a whole. At 2 sigmas
        for later stages too, three of the four pair misses of fresh seeds 83-85 stopped at 1.8-1.9 sigmas
        with a true effect left (84_020, 84_021, 85_007)."""
        return excess_fit > self.gate_sigma(later) * noise_fit

    def short_below_first_gate(self, gain: float, excess_fit: float, noise_fit: float, later: bool) -> bool:
        """A later stage searching between `next_sigma` and `name_sigma`, and a candidate removing less than
        `next_min_gain` of what is left: so near the noise, a small share is more likely the truth rig's form
        mismatch than physics (83_012: a dead time on top of a true coil lag took 24 % of a 1.7-sigma rest with
        dBIC -34; the true second effects of 84_020 and 84_021 took 71 % and 96 %)."""
        return later and not self.worth_searching(excess_fit, noise_fit) and gain < self.next_min_gain

    def decisive_below_gate(self, gain: float, dbic: float, excess_fit: float, noise_fit: float, later: bool) -> bool:
        """A first effect where the base stands between `weak_sigma` and `name_sigma` out in-sample, named because
        the evidence is decisive: it removes `weak_min_gain` of the held-out excess with very strong in-sample
        evidence (dBIC < strong_dbic). A base that is merely imperfect leaves a residual no catalogue form removes
        that well: on seeds 117-125 the effect-free rigs between 1 and 2 sigmas had best gains of 0.09-0.54, bar
        one at 0.77 with dBIC -9.2 (122_025); the weak supply droops below the gate (123_016, 124_001, 125_025)
        removed 79-95 % with dBIC -95 to -199 (a weak entrained air, 120_014: 74.9 %, just short; not tuned to it)."""
        return (
            not later
            and self.weak_sigma * noise_fit < excess_fit <= self.name_sigma * noise_fit
            and gain >= self.weak_min_gain
            and dbic < self.strong_dbic
        )

    def gate_sigma(self, later: bool = False) -> float:
        return self.next_sigma if later else self.name_sigma

    def evidenced(self, gain: float, dbic: float, rest_sigma: float = 0.0) -> bool:
        """A clear held-out gain with a better BIC, or a smaller held-out gain confirming very strong in-sample
        evidence when what it leaves is near the noise (`rest_sigma`: the held-out excess left with the winner,
        in noise sigmas). A small gain on a residual that still stands far out is the least bad catalogue
        entry, not an explanation (a 40 Hz sensor-line resonance: a dead time removed 11 % with dBIC -60 and
        left 23 sigma)."""
        small_ok = gain >= self.min_gain_strong and dbic < self.strong_dbic and rest_sigma <= self.unexplained_sigma
        return (gain >= self.min_gain and dbic < self.min_dbic) or small_ok

    def names(
        self,
        excess_heldout: float,
        noise_heldout: float,
        excess_fit: float,
        noise_fit: float,
        gain: float,
        dbic: float,
        rest_sigma: float,
        strength_distinct: bool,
        later: bool = False,
    ) -> bool:
        """Name the best candidate: the base error stands out held out and in-sample (or, for a first effect,
        a little less with decisive evidence), the candidate's evidence holds (with a larger share below the
        first gate), and its strength is distinguishable from the effect's off value."""
        return (
            excess_heldout > self.min_excess * noise_heldout
            and (
                self.worth_searching(excess_fit, noise_fit, later)
                or self.decisive_below_gate(gain, dbic, excess_fit, noise_fit, later)
            )
            and self.evidenced(gain, dbic, rest_sigma)
            and not self.short_below_first_gate(gain, excess_fit, noise_fit, later)
            and strength_distinct
        )

    def strength_distinct(self, wald_reaches_off: bool, lr_off: float) -> bool:
        """The strength is distinguishable from the effect's off value: its 95 % Wald interval (the Jacobian's)
        does not reach it, or, where that interval is not to be trusted, the profile likelihood excludes it
        (`lr_off` = N_eff ln(cost at the off value / cost at the fit), the off value being the base model,
        refitted: above the chi-square(1) 95 % quantile). A Wald interval is a local, quadratic approximation:
        it fails where the cost is flat in the strength near its off value but not at it (seed 78 case_009's
        line: inertance fitted near 0, the line's resistance and valve-chamber compliance doing the work; its
        interval spanned the whole range with dBIC -501 and 87 % of the held-out excess removed)."""
        return (not wald_reaches_off) or lr_off > self.strength_lr

    def explains_enough(self, total_gain: float, rest_sigma: float) -> bool:
        """The model with every named effect removes most of the base's held-out excess (`total_gain`), or
        leaves what it does not remove within the `unexplained` threshold of the noise (`rest_sigma`, held out).
        Each step's gate judges one effect against the model before it; this judges the answer. A residual
        still standing far out after the named effects removed a quarter of it is physics the catalogue does
        not hold, with the least bad entry on top (fresh seed 82 case_014, a 31 Hz sensor-line resonance: a
        dead time removed 27 % with dBIC -224 and left 8.2 sigmas). True effects of seeds 81-82 removed
        58-100 % (the 58 % leaving 1.4 sigmas)."""
        return total_gain >= self.min_total_gain or rest_sigma <= self.unexplained_sigma

    def stands_out(self, excess_heldout: float, noise_heldout: float, excess_fit: float, noise_fit: float) -> bool:
        return (
            excess_heldout > self.unexplained_sigma * noise_heldout and excess_fit > self.unexplained_sigma * noise_fit
        )

    def base_rivals(self, excess_widened_heldout: float, excess_effect_heldout: float) -> bool:
        """A base whose parameters left their stated ranges (and nothing else) reaches the held-out logs nearly
        as well as the model with the effect: a caveat on the named effect, not a veto (as a veto it turned three
        true deadband pairs of fresh seed 73 into `none`: a deadband is an F_0 offset within these logs).
        Seed 72's effect-free false alarms: held-out excess ratios widened / named 0.51-1.39; true deadband, air
        and leak cases of seed 55: 1.54-2.34."""
        return excess_widened_heldout <= self.rival_ratio * excess_effect_heldout

    def base_beats(self, excess_widened_heldout: float, excess_effect_heldout: float) -> bool:
        """The base with its parameters beyond their stated ranges (and no effect) reaches the held-out logs
        *better* than the model with the effect: the data do not ask for the effect, the effect is not named.
        At 1.0 (strictly better), not tuned: seeds 55/72/73 had true effects at ratios 1.11-14.9, and the two
        effect-free false alarms of seed 74 that a 1.0 would clear sat at 0.08 and 0.56."""
        return excess_widened_heldout < self.rival_veto_ratio * excess_effect_heldout

    def base_beyond_worth_searching(self, sigmas_before: float, sigmas_widened: float) -> bool:
        """An `unexplained` answer whose base, calibrated with its ranges widened, removes at least `min_gain` of the
        in-sample excess power (the share an effect must remove to be named): evidence that the rig's base lies
        outside its ranges, so the catalogue is searched again on the widened base. Where the base beyond its ranges
        removes less, it is not what hides an effect. Development set (single-wide-base seeds 117/118, 133_008):
        bases truly beyond their ranges removed 31-96 % (wide118 case_000's droop, 14 %, is left `unexplained`); the
        16 out-of-catalogue resonances of seeds 130-133 at most 6 %, 133_019's droop on an in-range base 7 %."""
        return sigmas_widened**2 <= (1.0 - self.min_gain) * sigmas_before**2

    def needed_beyond_rival(self, gain_over_rival: float, lr_off_on_rival: float) -> bool:
        """The effect fitted on top of a base beyond its ranges (a rival that `base_beats` it) is still asked for
        by the data: it removes at least `min_total_gain` of the rival's held-out excess (the share an answer must
        remove, `explains_enough`) and its strength is distinct from off there (the profile-likelihood test). Then
        the rival does not veto it (it stays a caveat). Not `min_gain`: on seeds 92-110 two effect-free rigs with
        their base beyond the ranges had an effect remove 34 and 36 % over the rival (true effects: 46-82 %)."""
        return gain_over_rival >= self.min_total_gain and lr_off_on_rival > self.strength_lr

    def tries_other_first(self, rest_sigma: float, rest_unexplained: bool) -> bool:
        """Greedy selection is fooled where the first effect named absorbs part of a second and leaves a rest no
        single entry removes (fresh seed 86 case_003, a deadband + line: entrained air named first, 13 noise
        sigmas left that neither the deadband nor the line then removed). Then the selection is run again from
        the stage-1 runners-up. At 5 sigmas (2.5x the `unexplained` gate): on seeds 83-88 the pairs named in
        full left 3.0-4.5 sigmas unexplained, the three greedy misses 7.4-13.4."""
        return rest_unexplained and rest_sigma >= self.other_first_sigma

    def other_first(self, validation_best: float, validation_other: float) -> bool:
        """A stage-1 runner-up close enough to the winner on the held-out logs to start the selection from."""
        return validation_other <= self.other_first_ratio * validation_best

    def prefers_other_first(self, rest_sigma_greedy: float, rest_sigma_other: float) -> bool:
        """The selection from another first effect leaves at most (1 - next_min_gain) of the greedy answer's
        held-out excess power: it explains most of what the greedy order could not (the same share a further
        effect below the first gate must remove)."""
        return rest_sigma_other**2 <= (1.0 - self.next_min_gain) * rest_sigma_greedy**2

    def settles_other_first(self, rest_sigma_kept: float) -> bool:
        """No further order is tried once the order kept leaves less than the bar that started trying them
        (`other_first_sigma`): a greedy answer leaving that little would have been accepted without trying any.
        Fresh seed 103 case_027: the line first left 3.5 sigmas and was kept; the sensor lag first, tried after it,
        took 26 s of the case's 123 s and left 5.9."""
        return rest_sigma_kept < self.other_first_sigma

    def prefers_richer(self, dbic_richer_vs_simpler: float) -> bool:
        """Occam among nested candidates: the richer one leads only on very strong in-sample evidence."""
        return dbic_richer_vs_simpler <= self.strong_dbic

    @property
    def rule(self) -> str:
        return (
            f"base error above noise > {self.name_sigma:g} sigma in the fit logs (> {self.weak_sigma:g} for a first "
            f"effect removing >= {100 * self.weak_min_gain:.0f} % with dBIC < {self.strong_dbic:g}; {self.next_sigma:g} "
            f"for a further effect, removing >= {100 * self.next_min_gain:.0f} % below {self.name_sigma:g}) and > "
            f"{self.min_excess} "
            f"sigma held out, winner removes >= {100 * self.min_gain:.0f} % of it held out with dBIC < {self.min_dbic}, or >= "
            f"{100 * self.min_gain_strong:.0f} % with dBIC < {self.strong_dbic}"
        )


@dataclass(frozen=True)
class RelativeGainPolicy:
    """The bring-your-own rule on one recording: RMSEs in the data's units, `noise` the noise floor."""

    min_gain: float = 0.05  # the candidate lowers the validation RMSE by more than 5 % of the current one
    noise_factor: float = 1.2  # ... while the current validation RMSE stands above 1.2 x the noise floor
    unexplained_factor: float = 2.0  # nothing named while the base stands 2 x above the noise: `unexplained`

    def worth_searching(self, rmse_validation: float, noise: float) -> bool:
        return rmse_validation > self.noise_factor * noise

    def names(
        self, rmse_current: float, rmse_candidate: float, bic_current: float, bic_candidate: float, noise: float
    ) -> bool:
        return (
            self.worth_searching(rmse_current, noise)
            and rmse_candidate < (1.0 - self.min_gain) * rmse_current
            and bic_candidate < bic_current
        )

    def stands_out(self, rmse_validation: float, noise: float) -> bool:
        return rmse_validation > self.unexplained_factor * noise

    @property
    def rule(self) -> str:
        return (
            f"validation RMSE above {self.noise_factor:g} x the noise floor, the candidate lowers it by > "
            f"{100 * self.min_gain:.0f} % with a lower BIC; nothing named while it stands > "
            f"{self.unexplained_factor:g} x the noise: unexplained"
        )
