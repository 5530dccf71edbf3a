"""The per-plant entry points (core/specialise.py): the same numbers as the generic integrator, a new file when a
dependency changes, and the generic path for plants that cannot be bound by name."""
from __future__ import annotations

import numpy as np
import pytest

from clutch_sim_ros.core import integrator as I
from clutch_sim_ros.core import specialise as S
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant

BUNDLED = ("valve_clutch", "amt_actuator", "shift_hydraulics")


def _profile_inputs(model):
    name = next(iter(model.profiles))
    t, values = model.profiles[name](0.3, 1000.0)
    return Inputs.of(t, **values)


@pytest.mark.parametrize("plant_id", BUNDLED)
def test_specialised_entry_points_give_the_generic_integrators_numbers(plant_id):
    cfg = load_config(plant=plant_id)
    plant = Plant(cfg)
    assert plant.entries is not I and plant.entries.__name__.startswith("clutch_sim_ros_specialised.")
    inputs = _profile_inputs(cfg.plant)
    k = plant.kernel
    U = plant.effective_inputs(inputs.t, inputs.matrix(cfg.plant, cfg.params))
    runs = []
    for entries in (plant.entries, I):
        out = np.zeros((k.nout, inputs.t.size))
        yf = np.zeros(k.nx)
        st, _ = entries.simulate_kernel(plant.fns, plant.P, plant.aug, inputs.t, U, plant.nsub, plant.max_halvings,
                                        plant.tol, plant.maxit, plant.reuse, plant.etol, out, yf, np.zeros(max(k.nd, 1)),
                                        np.zeros(max(k.nws, 1)))
        assert st == I.OK
        runs.append(out)
    scale = np.maximum(np.abs(runs[1]).max(axis=1, keepdims=True), 1e-30)
    assert np.all(np.abs(runs[0] - runs[1]) <= 1e-9 * scale), plant_id


def test_specialised_stepper_matches_the_generic_stepper():
    cfg = load_config()
    plant = Plant(cfg)
    special = plant.stepper()
    generic = plant.stepper()
    generic._step_kernel = I.step_kernel  # noqa: SLF001 - the generic entry point, same arguments
    for k in range(300):
        u = 0.6 if k > 20 else 0.0
        special.step(u, 10e5, 1e-3)
        generic.step(u, 10e5, 1e-3)
    assert abs(special.sensed[0] - generic.sensed[0]) <= 1e-6 and special.sensed[0] > 1e5


def test_the_generated_module_binds_every_plant_function_and_no_address_table():
    cfg = load_config()
    refs = S._importable(cfg.plant.kernel.functions)  # noqa: SLF001
    src = S._source("valve_clutch", "test", refs)  # noqa: SLF001
    assert "_functions(fa)" not in src
    for name, (mod, fn) in zip(I.FN_ORDER, refs):
        assert f"from {mod} import {fn} as {name}" in src
    for entry in S.ENTRY_POINTS:
        assert f"def {entry}(fa," in src
    compile(src, "<generated>", "exec")


def test_a_change_in_a_dependency_gives_a_new_key(tmp_path, monkeypatch):
    cfg = load_config()
    refs = S._importable(cfg.plant.kernel.functions)  # noqa: SLF001
    before = S._digest("valve_clutch", refs)  # noqa: SLF001
    kernel_file = S._dependency_files(refs)[-1]  # noqa: SLF001
    copy = tmp_path / "kernel.py"
    copy.write_bytes(open(kernel_file, "rb").read() + b"\n# changed\n")
    real_open = open

    def patched_open(path, *a, **kw):
        return real_open(copy if path == kernel_file else path, *a, **kw)

    monkeypatch.setattr("builtins.open", patched_open)
    assert S._digest("valve_clutch", refs) != before  # noqa: SLF001


def test_plants_that_cannot_be_bound_by_name_use_the_generic_integrator(monkeypatch):
    from numba import njit

    @njit(I.SIGS["derive"])
    def local_derive(P, aug, D):
        D[0] = 0.0

    assert S.entry_points("toy", (local_derive,)) is I
    cfg = load_config()
    monkeypatch.setenv("CLUTCH_SIM_SPECIALISE", "0")
    assert S.entry_points("valve_clutch", cfg.plant.kernel.functions) is I


def test_a_copy_of_the_package_never_prunes_another_copys_file(tmp_path, monkeypatch):
    """The source tree and its installed copy have different keys; generating one must keep the other's file."""
    monkeypatch.setenv("CLUTCH_SIM_CACHE_DIR", str(tmp_path))
    folder = tmp_path / "specialised"
    folder.mkdir()
    other_copy = folder / "plant_valve_clutch_0000beef_0123456789abcdef.py"
    other_copy.write_text("# another copy's current file\n")
    own_old = folder / f"plant_valve_clutch_{S._copy_tag()}_00000000deadbeef.py"  # noqa: SLF001
    own_old.write_text("# this copy's file of older sources\n")
    cfg = load_config()
    refs = S._importable(cfg.plant.kernel.functions)  # noqa: SLF001
    monkeypatch.setattr(S, "_source", lambda *a: "# generated\n")
    S._load("valve_clutch", "fedcba9876543210", refs)  # noqa: SLF001
    assert other_copy.exists() and not own_old.exists()
    assert (folder / f"plant_valve_clutch_{S._copy_tag()}_fedcba9876543210.py").exists()  # noqa: SLF001
