"""`clutch-sim diagnose-model`: the missing-physics diagnosis on a user's own base model and a CSV log.

MODEL.py defines `MODEL` (a `clutch_sim_ros.byom.BaseModel`) or a function `base_model()` returning one,
and optionally `EFFECTS`, a list of rig-specific `Effect`s added to the generic catalogue.
"""
from __future__ import annotations

import argparse
import csv
import importlib.util
import os
import sys

import numpy as np

__all__ = ["register", "run", "read_columns", "parse_ranges"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("diagnose-model", help="diagnose missing physics of your own base model on a CSV log",
                       description="Calibrate MODEL.py's base model on the fit samples, fit every candidate effect "
                                   "(dead time, sensor lag, deadband, backlash, line dynamics, ...), rank them by "
                                   "free-run error on the held-out samples plus BIC, and name the missing physics "
                                   "(or 'none'). See docs/byom.md.")
    p.add_argument("model", help="Python file defining MODEL (a byom.BaseModel) or base_model(); optional EFFECTS")
    p.add_argument("data", help="CSV log (a header row of column names, or none with --columns by index)")
    p.add_argument("--input", required=True, help="input column (name, or 0-based index)")
    p.add_argument("--output", required=True, help="measured output column (name, or 0-based index)")
    p.add_argument("--time", help="time column [s]; without it samples are numbered (time unit 'sample')")
    p.add_argument("--dt", type=float, help="sample period [s] when there is no time column")
    p.add_argument("--fit", help="fit samples, 1-based inclusive ranges 'A:B[,C:D]' (default: first half)")
    p.add_argument("--validate", help="validation samples, same syntax (default: second half)")
    p.add_argument("--effects", help="comma-separated catalogue ids to try (default: all)")
    p.add_argument("--max-effects", type=int, default=2, help="effects adopted at most, greedily (default 2)")
    p.add_argument("--min-gain", type=float, default=0.05,
                   help="relative validation-RMSE gain a candidate must reach (default 0.05)")
    p.add_argument("--json", help="write the JSON report here")
    p.add_argument("--plot", help="write a PNG: measured vs base vs diagnosed model, validation shaded")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _load_module(path: str):
    from ..errors import ConfigError

    if not os.path.isfile(path):
        raise ConfigError(f"{path}: model file not found")
    spec = importlib.util.spec_from_file_location(f"_byom_user_{abs(hash(os.path.abspath(path)))}", path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"{path}: not a Python file")
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except Exception as exc:  # noqa: BLE001 - user code: report it in one line
        raise ConfigError(f"{path}: importing the model failed: {type(exc).__name__}: {exc}") from None
    return mod


def load_model(path: str):
    """(BaseModel, extra effects) from a user's MODEL.py."""
    from ..byom import BaseModel, Effect
    from ..errors import ConfigError

    mod = _load_module(path)
    model = getattr(mod, "MODEL", None)
    if model is None and callable(getattr(mod, "base_model", None)):
        model = mod.base_model()
    if not isinstance(model, BaseModel):
        raise ConfigError(f"{path}: must define MODEL (a clutch_sim_ros.byom.BaseModel) or base_model()")
    extra = list(getattr(mod, "EFFECTS", []) or [])
    for e in extra:
        if not isinstance(e, Effect):
            raise ConfigError(f"{path}: EFFECTS must hold clutch_sim_ros.byom.Effect objects, got {type(e).__name__}")
    return model, extra


def read_columns(path: str) -> tuple[list[str], np.ndarray]:
    """(column names, float matrix) of a CSV; a first row that is not all numbers is the header.
    Lines starting with '#' are comments."""
    from ..errors import CodecError

    try:
        fh = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise CodecError(f"{path}: cannot open ({exc.strerror})") from None
    names: list[str] = []
    rows: list[list[float]] = []
    with fh:
        for lineno, row in enumerate(csv.reader(fh), start=1):
            if not row or row[0].lstrip().startswith("#"):
                continue
            cells = [c.strip() for c in row]
            try:
                vals = [float(c) for c in cells]
            except ValueError:
                if not names and not rows:
                    names = cells
                    continue
                bad = next(i for i, c in enumerate(cells) if not _is_float(c))
                col = names[bad] if bad < len(names) else str(bad)
                raise CodecError(f"{path}: line {lineno}: field {col!r}: not a number: {cells[bad]!r}") from None
            width = len(names) if names else (len(rows[0]) if rows else len(vals))
            if len(vals) != width:
                raise CodecError(f"{path}: line {lineno}: {len(vals)} fields, expected {width}")
            rows.append(vals)
    if not rows:
        raise CodecError(f"{path}: no data rows")
    data = np.array(rows, dtype=np.float64)
    if not names:
        names = [str(i) for i in range(data.shape[1])]
    return names, data


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _column(path: str, names: list[str], data: np.ndarray, key: str, what: str) -> np.ndarray:
    from ..errors import ConfigError

    if key in names:
        return data[:, names.index(key)]
    if key.isdigit() and int(key) < data.shape[1]:
        return data[:, int(key)]
    raise ConfigError(f"{path}: no {what} column {key!r}; columns are {', '.join(names)}")


def parse_ranges(spec: str, n: int, what: str) -> np.ndarray:
    """'A:B[,C:D]' 1-based inclusive sample ranges -> boolean mask of length n."""
    from ..errors import ConfigError

    mask = np.zeros(n, dtype=bool)
    for part in spec.split(","):
        try:
            a, b = (int(x) for x in part.split(":"))
        except ValueError:
            raise ConfigError(f"--{what}: {part!r} is not A:B (1-based inclusive sample numbers)") from None
        if not 1 <= a <= b <= n:
            raise ConfigError(f"--{what}: range {a}:{b} outside 1..{n}")
        mask[a - 1:b] = True
    return mask


def run(args: argparse.Namespace) -> int:
    from ..byom import Dataset, diagnose, plot_report
    from ..errors import ConfigError

    model, extra = load_model(args.model)
    names, data = read_columns(args.data)
    u = _column(args.data, names, data, args.input, "input")
    y = _column(args.data, names, data, args.output, "output")
    n = u.size
    if args.time is not None:
        t, unit = _column(args.data, names, data, args.time, "time"), "s"
    elif args.dt is not None:
        if not args.dt > 0:
            raise ConfigError(f"--dt must be > 0, got {args.dt}")
        t, unit = np.arange(n) * args.dt, "s"
    else:
        t, unit = np.arange(n, dtype=np.float64), "sample"
    fit_mask = parse_ranges(args.fit, n, "fit") if args.fit else np.arange(n) < n // 2
    val_mask = parse_ranges(args.validate, n, "validate") if args.validate else np.arange(n) >= n // 2
    if np.any(fit_mask & val_mask):
        raise ConfigError("--fit and --validate overlap: the validation samples must be held out")
    protocol = (f"fit samples {args.fit or f'1:{n // 2}'}, validate {args.validate or f'{n // 2 + 1}:{n}'}, "
                "free-run simulation from the first sample")
    ds = Dataset(t=t, u=u, y=y, fit=fit_mask, validate=val_mask, name=os.path.basename(args.data), time_unit=unit,
                 input_name=args.input, output_name=args.output, protocol=protocol)
    ids = [s.strip() for s in args.effects.split(",") if s.strip()] if args.effects else None
    report = diagnose(model, ds, effects=ids, extra_effects=extra, max_effects=args.max_effects,
                      min_gain=args.min_gain, progress=not args.quiet and sys.stderr.isatty())
    print(report.table())
    if args.json:
        report.write_json(args.json)
        print(f"report -> {args.json}")
    if args.plot:
        plot_report(report, ds, args.plot)
        print(f"plot -> {args.plot}")
    return 0
