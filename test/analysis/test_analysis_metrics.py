import numpy as np
import pytest

from clutch_sim_ros.analysis.metrics import (
    MIN_EFFECTIVE_SAMPLES,
    bic_of,
    effective_samples,
    likelihood_ratio,
    mean_nrmse,
    noise_floor,
    nrmse,
    residual_stats,
)


def test_nrmse_is_plant_reference_definition():
    y = np.array([0.0, 1.0, 2.0, 4.0])
    s = np.array([0.0, 2.0, 2.0, 3.0])
    # sqrt(mean(((y - s) / (max y - min y))^2)) = sqrt((0 + 1 + 0 + 1) / 4) / 4
    assert nrmse(y, s) == pytest.approx(np.sqrt(0.5) / 4.0)
    assert nrmse(y, y) == 0.0
    # normalised by the *measured* range, not the simulated one
    assert nrmse(y, 10 * s) != pytest.approx(nrmse(10 * y, 10 * s) * 10)
    assert mean_nrmse([y, y], [s, y]) == pytest.approx(np.sqrt(0.5) / 8.0)
    assert nrmse(np.ones(3), np.zeros(3)) == float("inf")
    with pytest.raises(ValueError):
        nrmse(y, s[:3])


@pytest.mark.parametrize("sigma", [1000.0, 2000.0, 3000.0])
def test_noise_floor_recovers_white_noise_on_a_clutch_like_signal(sigma):
    rng = np.random.default_rng(3)
    t = np.arange(3000) / 1000.0
    smooth = 5e5 * np.clip((t - 0.2) / 0.05, 0, 1) - 3e5 * (t > 1.5) + 1e5 * np.sin(2 * np.pi * t)
    y = smooth + rng.normal(0, sigma, t.size)
    y = np.round(y / 610.5) * 610.5  # 12-bit quantisation adds its own q^2/12
    expected = np.sqrt(sigma ** 2 + 610.5 ** 2 / 12)
    assert noise_floor(y) == pytest.approx(expected, rel=0.12)
    st = residual_stats(y, smooth)
    assert st["rms_Pa"] == pytest.approx(expected, rel=0.1)
    assert st["noise_floor_Pa"] == pytest.approx(expected, rel=0.12)


def test_noise_floor_of_a_clean_signal_is_small():
    t = np.linspace(0, 1, 1000)
    assert noise_floor(1e5 * np.sin(3 * t)) < 1.0


def test_bic_pays_ln_n_eff_per_parameter_and_counts_independent_samples():
    n_eff = effective_samples(6000, 20.0)
    assert n_eff == pytest.approx(300.0)
    assert effective_samples(50, 20.0) == MIN_EFFECTIVE_SAMPLES  # a long correlation never counts below the floor
    # one parameter more at the same cost costs ln(N_eff); the cost is a sum over logs, so per log it is the mean
    assert bic_of(0.02, 2, 4, n_eff) - bic_of(0.02, 2, 3, n_eff) == pytest.approx(np.log(n_eff))
    assert bic_of(0.02, 2, 3, n_eff) == pytest.approx(n_eff * np.log(0.01) + 3 * np.log(n_eff))
    # halving the cost is worth N_eff ln 2, which buys ln 2 N_eff / ln N_eff parameters
    assert bic_of(0.01, 2, 3, n_eff) < bic_of(0.02, 2, 3, n_eff) - n_eff * np.log(2) + 1e-9
    assert np.isfinite(bic_of(0.0, 2, 3, n_eff))  # a perfect fit does not take the log of zero
    # the nested fit's LR: zero with no gain, N_eff ln 2 for a halved cost, negative if the fit ended worse
    assert likelihood_ratio(0.02, 0.02, n_eff) == 0.0
    assert likelihood_ratio(0.02, 0.01, n_eff) == pytest.approx(n_eff * np.log(2))
    assert likelihood_ratio(0.01, 0.02, n_eff) < 0.0
