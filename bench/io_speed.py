#!/usr/bin/env python3
"""Speed of the bench-log I/O (a benchmark script, not a timed test), all figures from ONE run.

A 200 s log at 1 kHz (200 001 rows) with the plant-reference header time_s,current_cmd_A,p_supply_Pa,
p_clutch_Pa plus current_A, p_reduced_Pa, x_spool_m, written at the plant-reference precision. Median over
--repeats of:
  * read: the old pure-Python parser (`read_csv_careful`, today's error locator, called directly) vs the
    pyarrow path (`read_bench_csv`), and Parquet;
  * write: the old per-row printf writer (kept below as it was) vs `write_csv` (compiled, io/csv_format.py; the
    files must be byte-identical), and Parquet;
  * `clutch-sim simulate` on that log: in-process (read + simulate + write, JIT warm) and as a whole process
    minus its start-up (the same command on a 10 ms log), as multiples of real time (200 s).
It checks that both readers return the same values and that the old and new writers' files are the same bytes.

    python bench/io_speed.py [--repeats 5] [--skip-cli]

Figures depend on the machine load, printed before and after.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)

from clutch_sim_ros.core.params import load_config  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402
from clutch_sim_ros.io.benchlog import read_log, write_csv  # noqa: E402
from clutch_sim_ros.io.csv_log import default_format, read_bench_csv, read_csv_careful  # noqa: E402
from clutch_sim_ros.io.parquet_log import read_bench_parquet, write_bench_parquet  # noqa: E402

DURATION = 200.0
REFERENCE_FORMATS = {"time_s": "%.3f", "current_cmd_A": "%.3f", "p_supply_Pa": "%.4g", "p_clutch_Pa": "%.4g"}


def bench_columns(duration: float) -> dict[str, np.ndarray]:
    """A staircase-and-step current with 12-bit-quantised noisy pressures (shape of a real bench log)."""
    rng = np.random.default_rng(15)
    t = np.arange(int(round(duration * 1000)) + 1) / 1000.0
    cur = np.round(0.63 * (np.floor(t / 2.0) % 5) / 4 + 0.05 * (t % 10 > 5), 3)
    lsb = 25e5 / 4095
    p_cl = np.rint(np.clip(4e5 * cur / 0.63 + rng.normal(0, 2e3, t.size), 0, 25e5) / lsb) * lsb
    p_s = np.rint((1e6 + rng.normal(0, 2e3, t.size)) / lsb) * lsb
    return {"time_s": t, "current_cmd_A": cur, "p_supply_Pa": p_s, "p_clutch_Pa": p_cl,
            "current_A": cur + rng.normal(0, 1e-3, t.size), "p_reduced_Pa": p_cl * 1.01,
            "x_spool_m": 1e-3 * cur + rng.normal(0, 1e-6, t.size)}


def write_csv_printf(path: str, columns: dict[str, np.ndarray], metadata: dict[str, str],
                     formats: dict[str, str]) -> None:
    """The pure-Python writer this project had before pyarrow (one printf per cell), for the comparison."""
    names = list(columns)
    fmts = [formats.get(c, default_format(c)) for c in names]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        for k, v in metadata.items():
            fh.write(f"# {k}: {v}\n")
        fh.write(",".join(names) + "\n")
        cols = [np.asarray(columns[c]) for c in names]
        for i in range(len(cols[0])):
            fh.write(",".join(f % col[i] for f, col in zip(fmts, cols)) + "\n")


def median_time(fn, repeats: int) -> float:
    walls = []
    for _ in range(repeats):
        w0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - w0)
    return float(np.median(walls))


def process_time(args: list[str]) -> float:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=REPO)
    w0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "clutch_sim_ros", *args], check=True, env=env, cwd=REPO,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - w0


def same(a, b) -> bool:
    return list(a.columns) == list(b.columns) and all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-cli", action="store_true", help="skip the whole-process simulate figure")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; repeats {args.repeats}")
    cols = bench_columns(DURATION)
    meta = {"rig": "io-speed", "test": "staircase", "sample_rate_Hz": "1000"}
    with tempfile.TemporaryDirectory() as d:
        log_csv, old_csv, pq_path = (os.path.join(d, n) for n in ("log.csv", "old.csv", "log.parquet"))
        write_csv(log_csv, cols, meta, REFERENCE_FORMATS)
        log = read_bench_csv(log_csv)
        rows = len(log.t)
        size_mb = os.path.getsize(log_csv) / 1e6
        print(f"log: {DURATION:.0f} s at 1 kHz, {rows} rows x {len(cols)} columns, {size_mb:.1f} MB")
        checks = {"readers agree": same(read_csv_careful(log_csv), log)}

        t_read_old = median_time(lambda: read_csv_careful(log_csv), args.repeats)
        t_read_new = median_time(lambda: read_bench_csv(log_csv), args.repeats)
        t_write_old = median_time(lambda: write_csv_printf(old_csv, cols, meta, REFERENCE_FORMATS), args.repeats)
        t_write_new = median_time(lambda: write_csv(log_csv, cols, meta, REFERENCE_FORMATS), args.repeats)
        checks["writers' files byte-identical"] = open(old_csv, "rb").read() == open(log_csv, "rb").read()
        t_write_pq = median_time(lambda: write_bench_parquet(pq_path, log.columns, log.metadata), args.repeats)
        t_read_pq = median_time(lambda: read_bench_parquet(pq_path), args.repeats)
        checks["Parquet round trip exact"] = same(read_bench_parquet(pq_path), log)

        cfg = load_config()
        plant = Plant(cfg)
        sim_csv = os.path.join(d, "sim.csv")

        def simulate_in_process():
            lg = read_log(log_csv)
            res = plant.simulate(Inputs.make(lg.t, lg.current_cmd, lg.supply_setpoint(cfg.params.p_s_nominal)))
            write_csv(sim_csv, res.columns(), {"generator": "io_speed"})

        simulate_in_process()  # JIT warm
        t_plant = median_time(lambda: plant.simulate(Inputs.make(log.t, log.current_cmd, 1e6)), args.repeats)
        t_sim = median_time(simulate_in_process, args.repeats)
        t_write_sim = median_time(lambda: write_csv(sim_csv, plant.simulate(Inputs.make(log.t, log.current_cmd, 1e6))
                                                    .columns(), {}), args.repeats) - t_plant
        t_proc = t_start = None
        if not args.skip_cli:
            tiny = os.path.join(d, "tiny.csv")
            write_csv(tiny, {k: v[:11] for k, v in cols.items()}, meta, REFERENCE_FORMATS)
            process_time(["simulate", tiny, "--out", sim_csv])  # JIT cache warm
            starts, fulls = [], []
            for _ in range(max(args.repeats, 3)):  # interleaved, so a load change hits both alike
                starts.append(process_time(["simulate", tiny, "--out", sim_csv]))
                fulls.append(process_time(["simulate", log_csv, "--out", sim_csv]))
            t_start, t_proc = float(np.median(starts)), float(np.median(fulls))

    print(f"read CSV   old parser {t_read_old:8.3f} s   pyarrow {t_read_new:7.3f} s   "
          f"speed-up {t_read_old / t_read_new:6.1f}x")
    print(f"write CSV  old printf {t_write_old:8.3f} s   compiled {t_write_new:6.3f} s   "
          f"speed-up {t_write_old / t_write_new:6.1f}x")
    print(f"Parquet    read {t_read_pq:.3f} s ({t_read_old / t_read_pq:.0f}x the old CSV read), "
          f"write {t_write_pq:.3f} s")
    print(f"simulate in process: read + simulate + write {t_sim:.3f} s = {DURATION / t_sim:.0f}x real time "
          f"(plant alone {t_plant:.3f} s, writing the 7-column SIM.csv {t_write_sim:.3f} s)")
    if t_proc is not None:
        beyond = t_proc - t_start
        ratio = f"{DURATION / beyond:.0f}x real time" if beyond > 0 else "not measurable at this load"
        print(f"clutch-sim simulate process: {t_proc:.3f} s, start-up (10 ms log) {t_start:.3f} s, beyond start-up "
              f"{beyond:.3f} s = {ratio}")
    for name, ok in checks.items():
        print(f"check: {name}: {'yes' if ok else 'NO'}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
