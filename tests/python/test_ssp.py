"""ClutchSystem.ssp (written by `cargo xtask package`) run by two SSP masters, fmpy.ssp and libcosim
(libcosimpy), against the hand-wired co-simulation of cosim.py.

Both masters step in Jacobi order (every FMU steps from the values the connections carried at the
end of the previous step; connections are copied after all steps), so the plant applies each valve
command one communication step later than cosim.CoSimulation's Gauss-Seidel order. They are compared
bit for bit with cosim.JacobiCoSimulation, which steps the same FMUs in the same order.

What each master supports, as found here (fmpy 0.3.32, libcosimpy 0.0.6):
- fmpy.ssp.simulation.simulate_ssp: system input connectors (driven by `input={name: f(t)}`),
  Boolean connections. It parses ParameterBindings (read_ssd) but does not apply them: parameters
  reach the FMUs only through its `parameter_set` argument (hierarchical names, as in our
  system-level ClutchSystem.ssv), and it does not convert Boolean literals ("false" != 0.0 is
  True), so the test passes the SSV with typed values. Its connections start at 0.0 (not the
  initial outputs) and the system input reaches the controller one step late; the controller sees
  pressure 0 in its first step and reports a sensor fault until the first good samples.
- libcosim: cannot load an SSD with a connection from a system connector (its parser requires
  startElement) and applies only component-level ParameterBindings with bare names (no `prefix`,
  no system-level bindings). The test therefore runs it on a copy of the archive's own SSD with
  that one connection removed and the SSV bound to each component (inline ParameterValues), and
  drives controller.position_ref with libcosim's override manipulator. Its connections are
  initialised from the initial outputs, so it matches the Jacobi loop without fmpy's start quirks.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
from lxml import etree

import cosim

SSP = cosim.FMU_DIR / "ClutchSystem.ssp"
H = 1e-3
T_END = 1.0
START = 0.01  # the SSV's actuator.position_start (its default)
REFERENCE = cosim.step_reference(START, 0.018, 0.05)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}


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


def ssv_parameters(path) -> dict:
    """The system-level parameter set of the SSD: {"controller.law": 0, ...} with typed values."""
    ssd = read_ssd(str(path))
    (binding,) = ssd.system.parameterBindings
    assert binding.source == "resources/ClutchSystem.ssv"
    (pset,) = binding.parameterValues
    return {p.name: typed(p) for p in pset.parameters}


def split(params: dict) -> tuple[dict, dict]:
    ctrl = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith("controller.")}
    plant = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith("actuator.")}
    assert len(ctrl) + len(plant) == len(params)
    return ctrl, plant


def test_archive_structure(ssp, figures):
    with zipfile.ZipFile(ssp) as z:
        names = z.namelist()
        assert names == ["SystemStructure.ssd", "resources/ClutchSystem.ssv",
                         "resources/ClutchController.fmu", "resources/ClutchActuator.fmu"]
        for fmu in ("ClutchController", "ClutchActuator"):  # the very FMUs packaged beside it
            assert z.read(f"resources/{fmu}.fmu") == (cosim.FMU_DIR / f"{fmu}.fmu").read_bytes()
    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    system = ssd.system
    assert [(c.name, c.kind) for c in system.connectors] == [("position_ref", "input")]
    assert [(e.name, e.source) for e in system.elements] == [
        ("controller", "resources/ClutchController.fmu"), ("actuator", "resources/ClutchActuator.fmu")]
    conns = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in system.connections}
    assert conns == {
        (None, "position_ref", "controller", "position_ref"),
        ("actuator", "position", "controller", "position"),
        ("actuator", "pressure", "controller", "pressure"),
        ("controller", "valve_supply", "actuator", "valve_supply"),
        ("controller", "valve_exhaust", "actuator", "valve_exhaust"),
    }
    # Every SSV value is the FMU's own start value: binding the set changes nothing.
    params = ssv_parameters(ssp)
    for key in ("controller.law", "controller.deactivation", "controller.adaptive", "actuator.position_start"):
        assert key in params
    starts = {}
    for comp, fmu in (("controller", cosim.CONTROLLER_FMU), ("actuator", cosim.ACTUATOR_FMU)):
        for v in read_model_description(str(fmu)).modelVariables:
            starts[f"{comp}.{v.name}"] = (v.type, v.start, v.causality)
    for name, value in params.items():
        ty, start, causality = starts[name]
        assert causality == "parameter", name
        exp = {"Real": float, "Integer": int}.get(ty, lambda s: s in ("true", "1"))(start)
        assert value == exp, (name, value, start)
    figures(f"{len(params)} bound parameters: " + ", ".join(f"{k}={v}" for k, v in params.items()))


# ------------------------------------------------------------------------------------------------
# fmpy.ssp


def fmpy_parameter_set(params: dict) -> ParameterSet:
    pset = ParameterSet(name="ClutchSystem")
    for name, value in params.items():
        pset.parameters.append(Parameter(name=name, type=type(value).__name__, value=value))
    return pset


def run_fmpy(path, reference=REFERENCE, t_end=T_END, params=None):
    params = ssv_parameters(path) if params is None else params
    return simulate_ssp(str(path), stop_time=t_end, step_size=H, parameter_set=fmpy_parameter_set(params),
                        input={"position_ref": reference})


def test_fmpy_ssp_equals_the_jacobi_loop(ssp, figures):
    params = ssv_parameters(ssp)
    ctrl, plant = split(params)
    r = run_fmpy(ssp)
    jac = cosim.cosimulate_jacobi(REFERENCE, T_END, H, controller=ctrl, plant=plant, fmpy_ssp=True)
    # simulate_ssp's row k: the connectors after step k (plant at t_{k+1}, command decided in step k).
    n = min(len(r), jac.t.size - 1)
    assert n >= int(round(T_END / H)) - 1
    for sig in ("valve_supply", "valve_exhaust"):
        assert np.array_equal(r[f"controller.{sig}"][:n], jac[sig][:n].astype(bool)), sig
    for sig in ("position", "position_true", "pressure"):
        assert np.array_equal(r[f"actuator.{sig}"][:n], jac[sig][1:n + 1]), sig
    assert np.array_equal(r["controller.switch_count"][:n], jac["switch_count"][:n])
    # fmpy's zero-initialised connections: the controller's first step sees p = 0 -> sensor fault.
    first_fault = int(jac["fault_code"][0])
    fault_steps = int(np.count_nonzero(jac["fault_code"]))
    gs = cosim.cosimulate(REFERENCE, T_END, H, controller=ctrl, plant=plant)
    dx = float(np.max(np.abs(gs["position_true"][1:n + 1] - r["actuator.position_true"][:n])))
    figures(f"fmpy.ssp vs cosim Jacobi (fmpy start): {n} steps, valves and positions equal bit for bit; "
            f"fault code {first_fault} for {fault_steps} steps at the start (connections start at 0)\n"
            f"fmpy.ssp vs cosim Gauss-Seidel: max |dx1| = {dx * 1e3:.4f} mm "
            f"(one-step valve delay and the start), settle {settle_ms(r):.0f} ms vs {settle_ms_gs(gs):.0f} ms")


def settle_ms(r) -> float:
    t = r["time"] + H  # row k holds the plant at t_{k+1}
    x = r["actuator.position_true"]
    out = np.nonzero(np.abs(x - 0.018) > cosim.TOL)[0]
    return (t[out[-1] + 1] - 0.05) * 1e3


def settle_ms_gs(res) -> float:
    return cosim.settling_time(res, 0.05, T_END, 0.018) * 1e3


# ------------------------------------------------------------------------------------------------
# libcosim


def libcosim_copy(path: Path, dest: Path, overrides: dict | None = None) -> Path:
    """The archive extracted to `dest`, its SSD adapted to what libcosim parses (see the module
    docstring): the system-input connection dropped, the system-level SSV bound per component."""
    with zipfile.ZipFile(path) as z:
        z.extractall(dest)
    params = {**ssv_parameters(path), **(overrides or {})}
    tree = etree.parse(str(dest / "SystemStructure.ssd"))
    system = tree.getroot().find("ssd:System", NS)
    conns = system.find("ssd:Connections", NS)
    for c in conns.findall("ssd:Connection", NS):
        if c.get("startElement") is None:
            conns.remove(c)
    system.remove(system.find("ssd:ParameterBindings", NS))
    for comp in system.findall("ssd:Elements/ssd:Component", NS):
        name = comp.get("name")
        b = etree.SubElement(etree.SubElement(comp, f"{{{NS['ssd']}}}ParameterBindings"),
                             f"{{{NS['ssd']}}}ParameterBinding")
        ps = etree.SubElement(etree.SubElement(b, f"{{{NS['ssd']}}}ParameterValues"),
                              f"{{{NS['ssv']}}}ParameterSet", version="1.0", name=name)
        plist = etree.SubElement(ps, f"{{{NS['ssv']}}}Parameters")
        for key, value in params.items():
            if key.startswith(name + "."):
                p = etree.SubElement(plist, f"{{{NS['ssv']}}}Parameter", name=key.split(".", 1)[1])
                ty = {bool: "Boolean", int: "Integer", float: "Real"}[type(value)]
                text = str(value).lower() if isinstance(value, bool) else repr(value)
                etree.SubElement(p, f"{{{NS['ssv']}}}{ty}", value=text)
    tree.write(str(dest / "SystemStructure.ssd"), xml_declaration=True, encoding="UTF-8")
    return dest


def run_libcosim(directory: Path, reference=REFERENCE, t_end=T_END) -> dict:
    """Steps the execution in libcosim; returns per step k (after it, t_{k+1}) the plant outputs
    and the controller's valve commands."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)  # libcosim logs every FMI call otherwise
    ex = CosimExecution.from_ssp_file(str(directory))  # step size from the SSD's OSP annotation
    idx = {(s.name.decode() if isinstance(s.name, bytes) else s.name): s.index for s in ex.slave_infos()}
    c, a = idx["controller"], idx["actuator"]
    vr = {}
    for comp, fmu in ((c, cosim.CONTROLLER_FMU), (a, cosim.ACTUATOR_FMU)):
        vr[comp] = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    obs = CosimObserver.create_last_value()
    man = CosimManipulator.create_override()
    ex.add_observer(obs)
    ex.add_manipulator(man)
    n = int(round(t_end / H))
    out = {k: np.empty(n) for k in ("position", "position_true", "pressure", "valve_supply", "valve_exhaust")}
    plant_vrs = [vr[a]["position"], vr[a]["position_true"], vr[a]["pressure"]]
    valve_vrs = [vr[c]["valve_supply"], vr[c]["valve_exhaust"]]
    # The set point as the input's initial value (the override manipulator acts from the first step
    # on; without this the controller would initialise at position_ref's start value).
    ex.real_initial_value(c, vr[c]["position_ref"], reference(0.0))
    for k in range(n):
        man.slave_real_values(c, [vr[c]["position_ref"]], [reference(k * H)])
        assert ex.step(), f"libcosim step {k} failed"
        out["position"][k], out["position_true"][k], out["pressure"][k] = obs.last_real_values(a, plant_vrs)
        out["valve_supply"][k], out["valve_exhaust"][k] = obs.last_boolean_values(c, valve_vrs)
    return out


def test_libcosim_equals_the_jacobi_loop(ssp, tmp_path, figures):
    from libcosimpy.CosimExecution import CosimExecution

    # The archive as written: libcosim's SSP parser rejects the system-input connection.
    with pytest.raises(AssertionError):
        CosimExecution.from_ssp_file(str(ssp))
    ctrl, plant = split(ssv_parameters(ssp))
    r = run_libcosim(libcosim_copy(ssp, tmp_path / "ssp"))
    jac = cosim.cosimulate_jacobi(REFERENCE, T_END, H, controller=ctrl, plant=plant, ns_time=True)
    n = len(r["position"])
    for sig in ("valve_supply", "valve_exhaust"):
        assert np.array_equal(r[sig].astype(bool), jac[sig][:n].astype(bool)), sig
    for sig in ("position", "position_true", "pressure"):
        assert np.array_equal(r[sig], jac[sig][1:n + 1]), sig
    assert not jac["fault_code"].any()
    gs = cosim.cosimulate(REFERENCE, T_END, H, controller=ctrl, plant=plant)
    dx = float(np.max(np.abs(gs["position_true"][1:n + 1] - r["position_true"])))
    same = int(np.count_nonzero((gs["valve_supply"][:n] == jac["valve_supply"][:n])
                                & (gs["valve_exhaust"][:n] == jac["valve_exhaust"][:n])))
    figures(f"libcosim vs cosim Jacobi: {n} steps, valves and positions equal bit for bit\n"
            f"libcosim vs cosim Gauss-Seidel: max |dx1| = {dx * 1e3:.4f} mm, valve commands equal in "
            f"{same}/{n} steps (one-step valve delay)")


def test_the_ssv_reaches_the_fmus(ssp, tmp_path):
    """A changed SSV value (start position 12 mm, local law) is what both masters run."""
    changed = tmp_path / "changed.ssp"
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(changed, "w") as w:
        for name in z.namelist():
            data = z.read(name)
            if name == "resources/ClutchSystem.ssv":
                text = data.decode()
                for key, old, new in (("actuator.position_start", "0.01", "0.012"), ("controller.law", "0", "1")):
                    a = f'<ssv:Parameter name="{key}"><ssv:'
                    i = text.index(a)
                    j = text.index(f'value="{old}"', i)
                    text = text[:j] + f'value="{new}"' + text[j + len(f'value="{old}"'):]
                data = text.encode()
            w.writestr(name, data)
    params = ssv_parameters(changed)
    assert params["actuator.position_start"] == 0.012 and params["controller.law"] == 1
    ref = lambda t: 0.012  # noqa: E731  hold the start
    r = run_fmpy(changed, reference=ref, t_end=0.02)
    assert r["actuator.position_true"][0] == pytest.approx(0.012, abs=1e-6)
    lc = run_libcosim(libcosim_copy(changed, tmp_path / "lc"), reference=ref, t_end=0.02)
    assert lc["position_true"][0] == pytest.approx(0.012, abs=1e-6)
    # and libcosim ran the local law: equal to the Jacobi loop with law 1
    ctrl, plant = split(params)
    jac = cosim.cosimulate_jacobi(ref, 0.02, H, controller=ctrl, plant=plant, ns_time=True)
    assert np.array_equal(lc["position_true"], jac["position_true"][1:21])
    shutil.rmtree(tmp_path / "lc", ignore_errors=True)
