"""Co-simulation tools for the ClutchController + ClutchActuator FMUs.

- `scenarios`: the clutch sequences and the controller presets, loaded from the JSON that
  `cargo xtask export` (run by `cargo xtask package`) writes next to the FMUs;
- `master`: the fixed-step fmpy master (Gauss-Seidel and Jacobi), `cosimulate`;
- `actuator`: the ClutchActuator alone through fmpy.simulate_fmu, its valve-open bound;
- `metrics`: the checks that must hold for any controller and the figures of merit;
- `plots`: the demo's and the sweep's figures;
- `demo`, `sweep`: `python -m clutchsim.demo`, `python -m clutchsim.sweep` (cargo xtask demo / sweep);
- `pil_traces`, `validate`: what `cargo xtask pil` and `cargo xtask package` run;
- `experiments`: the spreads and ablations of the adaptive controller (docs/experiments/).
"""
