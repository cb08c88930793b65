"""ClutchSystem.ssp (written by `cargo xtask package`), unchanged, run by three SSP masters: fmpy.ssp,
libcosim (libcosimpy) and Ecos (ecospy), each against the hand-wired loop of clutchsim.master.

All three step in Jacobi order (every FMU steps from the values the connections carried at the end
of the previous step), so the plant applies each valve command one communication step later than
master.CoSimulation's Gauss-Seidel order. Each is compared bit for bit with master.JacobiCoSimulation
in the master's own way of passing time and filling the connections at the start:
- fmpy.ssp.simulation.simulate_ssp: time accumulated (t += h); connections start at 0, so the
  controller's first step sees pressure 0 and reports a sensor fault until the first good samples.
  It applies no ParameterBindings; parameters (and the set point) go in as its `parameter_set`.
- libcosim: time in integer nanoseconds; connections start from the initial outputs; it applies
  the component-level bindings.
- Ecos: time accumulated; the plant's first step sees both valves closed; it applies the sets
  named in init(parameter_set=...).

The set point controller.position_ref is an unconnected input (a connection from a system
connector stops libcosim and Ecos; see xtask/src/ssp.rs). Each master drives it its own way:
fmpy only as a constant (parameter_set, before initialisation); libcosim with its override
manipulator, Ecos with set_real, both between steps (docs/ssp.md).

Last, Ecos runs the FMU pairs themselves, FMI 2.0 and FMI 3.0 (Ecos loads both versions).
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

from clutchsim import master, metrics, scenarios

SSP = scenarios.FMU_DIR / "ClutchSystem.ssp"
H = 1e-3
T_END = 1.0
START = 0.01  # the SSV's actuator.position_start and controller.position_ref (their defaults)
TARGET = 0.018
REFERENCE = scenarios.step_reference(START, TARGET, 0.05)
PARAMETER_SET = "ClutchSystem"  # both components' sets carry this name (xtask/src/ssp.rs)
PLANT_OUT = ("position", "position_true", "pressure")


@pytest.fixture(scope="module")
def ssp():
    if not SSP.exists():
        pytest.fail(f"missing {SSP}: `cargo xtask package` writes it")
    return SSP


def typed(p) -> object:
    if p.type == "Real":
        return float(p.value)
    if p.type == "Integer":
        return int(p.value)
    if p.type == "Boolean":
        return {"true": True, "false": False, "1": True, "0": False}[p.value]
    raise ValueError(f"{p.name}: type {p.type}")


def bound_parameters(path) -> dict:
    """Every component's bound set, with hierarchical names: {"controller.law": 0, ...}."""
    out = {}
    for e in read_ssd(str(path)).system.elements:
        (binding,) = e.parameterBindings
        assert binding.source == f"resources/{e.name}.ssv"
        (pset,) = binding.parameterValues
        assert pset.name == PARAMETER_SET
        out.update({f"{e.name}.{p.name}": typed(p) for p in pset.parameters})
    return out


def split(params: dict) -> tuple[dict, dict]:
    ctrl = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith("controller.")}
    plant = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith("actuator.")}
    assert len(ctrl) + len(plant) == len(params)
    ctrl.pop("position_ref")  # the set point: the reference function of each run
    return ctrl, plant


def test_archive_structure(ssp, figures):
    with zipfile.ZipFile(ssp) as z:
        assert z.namelist() == ["SystemStructure.ssd", "resources/controller.ssv", "resources/actuator.ssv",
                                "resources/ClutchController.fmu", "resources/ClutchActuator.fmu"]
        for fmu in ("ClutchController", "ClutchActuator"):  # the very FMUs packaged beside it
            assert z.read(f"resources/{fmu}.fmu") == (scenarios.FMU_DIR / f"{fmu}.fmu").read_bytes()
    system = read_ssd(str(ssp)).system  # validates against the SSP 1.0 schema
    assert system.connectors == []  # no system boundary: what libcosim and Ecos cannot connect
    assert [(e.name, e.source) for e in system.elements] == [
        ("controller", "resources/ClutchController.fmu"), ("actuator", "resources/ClutchActuator.fmu")]
    conns = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in system.connections}
    assert conns == {
        ("actuator", "position", "controller", "position"),
        ("actuator", "pressure", "controller", "pressure"),
        ("controller", "valve_supply", "actuator", "valve_supply"),
        ("controller", "valve_exhaust", "actuator", "valve_exhaust"),
    }
    # no connector for an unconnected input: fmpy would write 0 into it before every step
    (controller,) = [e for e in system.elements if e.name == "controller"]
    assert {c.name for c in controller.connectors if c.kind == "input"} == {"position", "pressure"}
    # Every bound value is the FMU's own start value: binding the sets changes nothing.
    params = bound_parameters(ssp)
    starts = {}
    for comp, fmu in (("controller", master.CONTROLLER_FMU), ("actuator", master.ACTUATOR_FMU)):
        for v in read_model_description(str(fmu)).modelVariables:
            starts[f"{comp}.{v.name}"] = (v.type, v.start)
    for name, value in params.items():
        ty, start = starts[name]
        exp = {"Real": float, "Integer": int}.get(ty, lambda s: s in ("true", "1"))(start)
        assert value == exp, (name, value, start)
    assert params["controller.position_ref"] == START
    figures(f"{len(params)} bound values: " + ", ".join(f"{k}={v}" for k, v in params.items()))


# ------------------------------------------------------------------------------------------------
# The three masters


def run_fmpy(path, set_point: float, t_end=T_END, overrides=None) -> dict:
    """simulate_ssp with the archive's bound values (and the set point) as its parameter_set;
    row k: the connectors after step k."""
    pset = ParameterSet(name=PARAMETER_SET)
    for name, value in {**bound_parameters(path), "controller.position_ref": set_point, **(overrides or {})}.items():
        pset.parameters.append(Parameter(name=name, type=type(value).__name__, value=value))
    r = simulate_ssp(str(path), stop_time=t_end, step_size=H, parameter_set=pset)
    out = {k: r[f"actuator.{k}"] for k in PLANT_OUT}
    out.update({k: r[f"controller.{k}"] for k in ("valve_supply", "valve_exhaust")})
    return out


def _vrs(fmu) -> dict:
    return {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}


def run_libcosim(path, reference=REFERENCE, t_end=T_END) -> dict:
    """libcosim on the .ssp file; the set point through its override manipulator before each step.
    Row k: after step k (t_{k+1}) the plant outputs and the controller's valve commands."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)  # libcosim logs every FMI call otherwise
    ex = CosimExecution.from_ssp_file(str(path))  # step size from the SSD's OSP annotation
    idx = {(s.name.decode() if isinstance(s.name, bytes) else s.name): s.index for s in ex.slave_infos()}
    c, a = idx["controller"], idx["actuator"]
    vc, va = _vrs(master.CONTROLLER_FMU), _vrs(master.ACTUATOR_FMU)
    obs = CosimObserver.create_last_value()
    man = CosimManipulator.create_override()
    ex.add_observer(obs)
    ex.add_manipulator(man)
    n = int(round(t_end / H))
    out = {k: np.empty(n) for k in (*PLANT_OUT, "valve_supply", "valve_exhaust")}
    # the set point at t = 0 as the input's initial value (the manipulator acts from the first step)
    ex.real_initial_value(c, vc["position_ref"], reference(0.0))
    for k in range(n):
        man.slave_real_values(c, [vc["position_ref"]], [reference(k * H)])
        assert ex.step(), f"libcosim step {k} failed"
        out["position"][k], out["position_true"][k], out["pressure"][k] = obs.last_real_values(
            a, [va[s] for s in PLANT_OUT])
        out["valve_supply"][k], out["valve_exhaust"][k] = obs.last_boolean_values(
            c, [vc["valve_supply"], vc["valve_exhaust"]])
    return out


def _ecos_record(sim, reference, t_end) -> dict:
    """Steps an initialised Ecos simulation, the set point with set_real before each step
    (set_real returns nothing; a miss shows in the comparison), and records the plant outputs
    and the valve commands; then frees it."""
    n = int(round(t_end / H))
    out = {k: np.empty(n) for k in (*PLANT_OUT, "valve_supply", "valve_exhaust")}
    for k in range(n):
        sim.set_real("controller::position_ref", reference(k * H))
        sim.step()
        for s in PLANT_OUT:
            out[s][k] = sim.get_real(f"actuator::{s}")
        for s in ("valve_supply", "valve_exhaust"):
            out[s][k] = sim.get_bool(f"controller::{s}")
    sim.terminate()
    sim.free()
    return out


def run_ecos(path, reference=REFERENCE, t_end=T_END) -> dict:
    """Ecos on the .ssp file with the bound sets; the set point with set_real before each step."""
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("warn")
    sim = EcosSimulation(ssp_path=str(path), step_size=H)
    sim.init(parameter_set=PARAMETER_SET)
    return _ecos_record(sim, reference, t_end)


def assert_equals_jacobi(r: dict, jac, n: int):
    for sig in ("valve_supply", "valve_exhaust"):
        assert np.array_equal(np.asarray(r[sig][:n], bool), jac[sig][:n].astype(bool)), sig
    for sig in PLANT_OUT:
        assert np.array_equal(r[sig][:n], jac[sig][1:n + 1]), sig


def test_libcosim_and_ecos_run_the_archive_as_the_jacobi_loop(ssp, figures):
    ctrl, plant = split(bound_parameters(ssp))
    n = int(round(T_END / H))
    lc = run_libcosim(ssp)
    assert_equals_jacobi(lc, master.cosimulate_jacobi(REFERENCE, T_END, H, ctrl, plant, ns_time=True), n)
    ec = run_ecos(ssp)
    jac_ecos = master.cosimulate_jacobi(REFERENCE, T_END, H, ctrl, plant, sum_time=True, closed_start=True)
    assert_equals_jacobi(ec, jac_ecos, n)
    assert not jac_ecos["fault_code"].any()
    # The two masters against each other: the same valve decisions; positions equal up to the
    # rounding of their communication points (nanoseconds against sums).
    for sig in ("valve_supply", "valve_exhaust"):
        assert np.array_equal(lc[sig], ec[sig]), sig
    dx = float(np.max(np.abs(lc["position_true"] - ec["position_true"])))
    assert dx < 1e-12
    gs = master.cosimulate(REFERENCE, T_END, H, controller=ctrl, plant=plant)
    dgs = float(np.max(np.abs(gs["position_true"][1:n + 1] - lc["position_true"])))
    figures(f"libcosim and Ecos on the unchanged archive, 10 -> 18 mm at 50 ms: each equal bit for bit to the "
            f"Jacobi loop in its time convention ({n} steps); libcosim vs Ecos: same valve commands, "
            f"max |dx1| = {dx:.1e} m\nvs the Gauss-Seidel loop: max |dx1| = {dgs * 1e3:.4f} mm (one-step valve delay)")


def test_all_three_masters_run_the_archive(ssp, figures):
    """A constant set point (what fmpy's simulate_ssp can drive): all three run the archive as it is."""
    ctrl, plant = split(bound_parameters(ssp))
    hold = lambda t: TARGET  # noqa: E731
    n = int(round(T_END / H)) - 1  # simulate_ssp's rows: the steps it took before stop_time
    fm = run_fmpy(ssp, TARGET)
    assert_equals_jacobi(fm, master.cosimulate_jacobi(hold, T_END, H, ctrl, plant, fmpy_ssp=True), n)
    lc = run_libcosim(ssp, hold)
    assert_equals_jacobi(lc, master.cosimulate_jacobi(hold, T_END, H, ctrl, plant, ns_time=True), n)
    ec = run_ecos(ssp, hold)
    assert_equals_jacobi(ec, master.cosimulate_jacobi(hold, T_END, H, ctrl, plant, sum_time=True, closed_start=True), n)
    rows = []
    for name, r in (("fmpy", fm), ("libcosim", lc), ("Ecos", ec)):
        x = r["position_true"][:n]
        err = float(np.max(np.abs(x[-100:] - TARGET)))
        assert err < metrics.TOL, name
        out = np.nonzero(np.abs(x - TARGET) > metrics.TOL)[0]
        rows.append(f"{name}: settled at {(out[-1] + 2) * H * 1e3:.0f} ms, last 0.1 s within {err * 1e3:.3f} mm")
    figures("10 -> 18 mm from t = 0 on the unchanged archive, each master bit for bit its Jacobi loop:\n" + "\n".join(rows))


def test_the_bound_sets_reach_the_fmus(ssp, tmp_path):
    """Changed SSV values (start position 12 mm, local law) are what libcosim and Ecos run."""
    changed = tmp_path / "changed.ssp"
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(changed, "w") as w:
        for name in z.namelist():
            data = z.read(name)
            for ssv, key, old, new in (("actuator", "position_start", "0.01", "0.012"),
                                       ("controller", "position_ref", "0.01", "0.012"),
                                       ("controller", "law", "0", "1")):
                if name == f"resources/{ssv}.ssv":
                    text = data.decode()
                    i = text.index(f'<ssv:Parameter name="{key}">')
                    j = text.index(f'value="{old}"', i)
                    data = (text[:j] + f'value="{new}"' + text[j + len(f'value="{old}"'):]).encode()
            w.writestr(name, data)
    params = bound_parameters(changed)
    assert params["actuator.position_start"] == 0.012 and params["controller.law"] == 1
    ctrl, plant = split(params)
    hold = lambda t: 0.012  # noqa: E731
    jac = master.cosimulate_jacobi(hold, 0.02, H, ctrl, plant, ns_time=True)
    lc = run_libcosim(changed, hold, 0.02)
    assert np.array_equal(lc["position_true"], jac["position_true"][1:21])
    ec = run_ecos(changed, hold, 0.02)
    assert ec["position_true"][0] == pytest.approx(0.012, abs=1e-6)
    jac_ecos = master.cosimulate_jacobi(hold, 0.02, H, ctrl, plant, sum_time=True, closed_start=True)
    assert np.array_equal(ec["position_true"], jac_ecos["position_true"][1:21])
    # the Jacobi loops above ran law 1 as well; that Ecos holds it too:
    from ecospy import EcosSimulation

    sim = EcosSimulation(ssp_path=str(changed), step_size=H)
    sim.init(parameter_set=PARAMETER_SET)
    assert sim.get_integer("controller::law") == 1
    sim.terminate()
    sim.free()


# ------------------------------------------------------------------------------------------------
# Ecos on the FMUs themselves (no SSP): the FMI 2.0 pair and the FMI 3.0 pair


def run_ecos_pair(fmus, reference=REFERENCE, t_end=T_END) -> dict:
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    ss = EcosSimulationStructure()
    ss.add_model("controller", str(fmus[0]))
    ss.add_model("actuator", str(fmus[1]))
    for s in ("position", "pressure"):
        ss.make_real_connection(f"actuator::{s}", f"controller::{s}")
    for s in ("valve_supply", "valve_exhaust"):
        ss.make_bool_connection(f"controller::{s}", f"actuator::{s}")
    sim = EcosSimulation(structure=ss, step_size=H)
    sim.init()
    return _ecos_record(sim, reference, t_end)


def test_ecos_runs_the_fmi2_and_the_fmi3_pair(figures):
    n = int(round(T_END / H))
    jac = master.cosimulate_jacobi(REFERENCE, T_END, H, sum_time=True, closed_start=True)
    r2 = run_ecos_pair((master.CONTROLLER_FMU, master.ACTUATOR_FMU))
    assert_equals_jacobi(r2, jac, n)
    r3 = run_ecos_pair(master.FMI3_PAIR)
    for k in r2:
        assert r3[k].tobytes() == r2[k].tobytes(), k
    figures(f"Ecos, FMI 2.0 pair and FMI 3.0 pair, 10 -> 18 mm at 50 ms: {n} steps, bit for bit the Jacobi loop "
            f"and each other")
