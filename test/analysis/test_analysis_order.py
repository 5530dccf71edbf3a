"""The diagnosis gives the same answer whatever the order of the logs and the number of threads (issue 14 item 5)."""
import numpy as np
import pytest

from clutch_sim_ros.analysis.dataset import load_logs
from clutch_sim_ros.analysis.diagnose import DiagnoseOptions, canonical_order, diagnose, validation_folds
from clutch_sim_ros.core.params import load_config

from .helpers_analysis import make_logs, perturbed

OFF_CENTRE = {"k_a": 0.7, "F_0": 0.35, "C_d": 0.6, "c_v": 0.5, "V_dead": 0.4, "k_pack": 0.55}


def _summary(d):
    """What must not depend on the order: the answer, its fitted values, the held-out figures, per log by name."""
    return {"effect": d.effect,
            "final": {k: dict(v) for k, v in d.final_model.effects.items()},
            "params": dict(d.final_model.params),
            "ranking": [(c.effect, c.nrmse_fit, c.nrmse_validation) for c in d.ranking],
            "base_validation": d.base.nrmse_validation,
            "per_log": {p["log"]: (p["nrmse_calibrated"], p["nrmse_after"], p["nrmse_heldout_calibrated"])
                        for p in d.per_log},
            "decision": {k: v for k, v in d.decision.items() if isinstance(v, (int, float))}}


def _assert_same(a, b):
    assert a["effect"] == b["effect"]
    assert a["final"].keys() == b["final"].keys()
    for e in a["final"]:
        for k, v in a["final"][e].items():
            assert b["final"][e][k] == pytest.approx(v, rel=1e-9, abs=1e-15), (e, k)
    assert b["params"] == pytest.approx(a["params"], rel=1e-9)
    assert [r[0] for r in a["ranking"]] == [r[0] for r in b["ranking"]]
    np.testing.assert_allclose([r[1:] for r in b["ranking"]], [r[1:] for r in a["ranking"]], rtol=1e-9)
    assert b["base_validation"] == pytest.approx(a["base_validation"], rel=1e-9)
    assert a["per_log"].keys() == b["per_log"].keys()
    for name, v in a["per_log"].items():
        assert b["per_log"][name] == pytest.approx(v, rel=1e-9)
    assert b["decision"] == pytest.approx(a["decision"], rel=1e-9)


def test_folds_hold_every_log_out_once():
    assert validation_folds(3, []) == [([1, 2], [0]), ([0, 2], [1]), ([0, 1], [2])]
    assert validation_folds(3, [1]) == [([0, 2], [1])]
    assert validation_folds(1, []) == []


def test_same_report_for_every_order_of_the_logs_and_both_thread_counts(tmp_path):
    cfg = load_config()
    truth = perturbed(cfg, OFF_CENTRE).with_effects({"dead_time": {"delay_s": 0.010}})
    paths = make_logs(truth, str(tmp_path), noise_Pa=1500.0, seed=4)
    logs = load_logs(paths, cfg.params.p_s_nominal)
    orders = [(0, 1, 2), (2, 1, 0), (1, 2, 0)]
    assert len({tuple(canonical_order([logs[k] for k in o])) for o in orders}) == len(orders)  # positions differ...
    assert len({tuple(o[k] for k in canonical_order([logs[k] for k in o])) for o in orders}) == 1  # ...logs do not
    ref = None
    for order, jobs in zip(orders, (2, 1, 2)):
        opt = DiagnoseOptions(candidates=["dead_time", "leakage"], jobs=jobs, progress=False, polish_top=2)
        d = diagnose(cfg, [logs[k] for k in order], opt)
        assert [p["log"] for p in d.per_log] == [logs[k].name for k in order]  # reported in the given order
        got = _summary(d)
        if ref is None:
            ref = got
            assert ref["effect"] == "dead_time"        # the case itself is not trivial
            assert len(d.validation_logs) == 3          # every log held out once
            assert np.isfinite(ref["base_validation"]) and ref["ranking"][0][0] == "dead_time"
        else:
            _assert_same(ref, got)


def test_explicit_validation_index_refers_to_the_given_order(tmp_path):
    cfg = load_config()
    paths = make_logs(perturbed(cfg, OFF_CENTRE), str(tmp_path), noise_Pa=1500.0, seed=6)
    logs = load_logs(paths, cfg.params.p_s_nominal)
    opt = DiagnoseOptions(candidates=["leakage"], jobs=2, progress=False, validation=[0], polish_top=1)
    d = diagnose(cfg, [logs[2], logs[0], logs[1]], opt)
    assert d.validation_logs == [logs[2].name]
    roles = {p["log"]: p["role"] for p in d.per_log}
    assert roles == {logs[2].name: "validation", logs[0].name: "fit", logs[1].name: "fit"}
    assert d.fit_logs == sorted([logs[0].name, logs[1].name])
