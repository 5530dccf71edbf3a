#!/usr/bin/env python3
"""Could a base that may leave its ranges compete with a named effect? For chosen cases of a discovery run: the
base calibrated on the three fit logs within its ranges and with every range widened by one width (the better of
the start at the bounded fit and at the nominal values), against the named model's error (results.json).

    python bench/discovery_widened_base.py /tmp/disc72 case_006 case_010 case_014 case_016
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from clutch_sim_ros.analysis import diagnose as D  # noqa: E402
from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model, set_jobs  # noqa: E402
from clutch_sim_ros.analysis.calibrate import bound_flags, calibrate, uncertain_fit_params  # noqa: E402
from clutch_sim_ros.analysis.dataset import load_logs  # noqa: E402
from clutch_sim_ros.analysis.discovery import _programme_order  # noqa: E402
from clutch_sim_ros.analysis.metrics import noise_floor  # noqa: E402
from clutch_sim_ros.core.params import load_config  # noqa: E402


def excess(nrmse: float, noise: float) -> float:
    return float(np.sqrt(max(nrmse**2 - noise**2, 0.0)))


def main() -> None:
    set_jobs(1)
    root, names = sys.argv[1], sys.argv[2:]
    run = {r["case"]: r for r in json.load(open(os.path.join(root, "results.json")))["results"]}
    cfg = load_config()
    unc = uncertain_fit_params(cfg)
    wide = [D._widened(p) for p in unc]  # noqa: SLF001 - the diagnosis's own widening
    nominal = Model({p.name: getattr(cfg.params, p.name) for p in unc}, {})
    for name in names:
        r = run[name]
        cdir = os.path.join(root, "cases", name)
        logs = _programme_order(cdir, sorted(f for f in os.listdir(cdir) if f.endswith(".csv")))
        fit = load_logs([os.path.join(cdir, f) for f in logs[:-1]], cfg.params.p_s_nominal)
        sim = BatchSimulator(cfg, fit)
        idx = list(range(len(fit)))
        base = calibrate(sim, unc, nominal, idx, max_nfev=30)
        starts = (np.array([w.to_unit(p.from_unit(z)) for p, w, z in zip(unc, wide, base.z)]), None)
        best = min((calibrate(sim, wide, nominal, idx, z0=z0, max_nfev=30) for z0 in starts), key=lambda x: x.cost)
        noise = float(np.sqrt(np.mean([(noise_floor(lg.p_meas) / lg.span) ** 2 for lg in fit])))
        w, n = excess(float(np.mean(best.nrmse)), noise), excess(r["nrmse_fit_after"], noise)
        print(f"{name} [{r['kind']}] truth {r['truth_effects'] or 'none'} named {r['predicted_effects']}: base "
              f"{100 * np.mean(base.nrmse):.3f} % ({len(bound_flags(base))} at bounds), widened "
              f"{100 * np.mean(best.nrmse):.3f} %, named {100 * r['nrmse_fit_after']:.3f} %, noise {100 * noise:.3f} %;"
              f" excess ratio widened / named {w / n if n > 0 else float('inf'):.2f}", flush=True)


if __name__ == "__main__":
    main()
