"""`python -m clutchsim.pil_traces OUT PRECISION`: the closed-loop traces `cargo xtask pil` replays on
the ECU firmware under QEMU, recorded with fmpy from the packaged FMUs.

Per case k: trace{k}.bin (header CLTRACE2, samples, firmware preset code; per sample t, position_ref,
position, pressure, position_ref_preview as little-endian f64), expected{k}.bin (header CLEXPEC2;
per sample valve code, mode, fault code, fault flag as bytes, velocity_est and x3_est as f64) and
case{k}.txt (the case's name). The firmware preset code is the preset's position in presets.json
(Config::PRESETS, clutch_ecu::Preset).
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

from .master import cosimulate
from .scenarios import NOISY_SENSORS, clutch_sequence, clutch_sequences, presets

# (name, preset, plant parameters, reference, duration [s])
CASES = [
    ("clutch sequence, nominal plant", "paper", {}, clutch_sequence, 3.0),
    ("clutch sequence, load-model error (plant Kl, Ll, Ml x 1.25)", "paper",
     {"Kl": 5000.0, "Ll": 625.0, "Ml": 25000.0}, clutch_sequence, 3.0),
    ("adaptive controller, two clutch sequences, plant Kl, Ll, Ml x 0.7, 1.3, 0.7, sensor noise", "adaptive",
     {"Kl": 2800.0, "Ll": 650.0, "Ml": 14000.0, **NOISY_SENSORS}, clutch_sequences, 6.0),
    ("PWM + PID baseline, clutch sequence, nominal plant, sensor noise", "pwm_pid", dict(NOISY_SENSORS),
     clutch_sequence, 3.0),
    ("adaptive controller with a 30 ms reference preview, two clutch sequences, plant Kl, Ll, Ml x 1.3, 1.3, 0.7, "
     "sensor noise", "adaptive_preview", {"Kl": 5200.0, "Ll": 650.0, "Ml": 14000.0, **NOISY_SENSORS},
     clutch_sequences, 6.0),
]


def record(out: Path, precision: int) -> None:
    all_presets = presets()
    codes = {name: i for i, name in enumerate(all_presets)}
    for k, (name, preset, plant, reference, t_end) in enumerate(CASES):
        print(f"recording trace {k + 1}/{len(CASES)}: {name} (controller precision {precision}) ...", flush=True)
        res = cosimulate(reference=reference, t_end=t_end, h=1e-3, plant=plant,
                         controller={"precision": precision, **all_presets[preset]})
        # Row i: plant measurement at t_i (what the master set on the controller FMU before the
        # step from t_i) and the controller's decision from that sample. The last row only repeats
        # the previous decision, so it is left out.
        n = len(res.t) - 1
        pos, pres = res["position"], res["pressure"]
        sup, exh = res["valve_supply"], res["valve_exhaust"]
        mode, code, fault = res["mode"], res["fault_code"], res["fault"]
        # The preview input as the master fed it (x1* itself where the preset has none).
        ahead = res.ref if res.ref_ahead is None else res.ref_ahead
        with open(out / f"trace{k}.bin", "wb") as f:
            f.write(b"CLTRACE2" + struct.pack("<II", n, codes[preset]))
            for i in range(n):
                f.write(struct.pack("<5d", float(res.t[i]), float(res.ref[i]), float(pos[i]), float(pres[i]),
                                    float(ahead[i])))
        with open(out / f"expected{k}.bin", "wb") as f:
            f.write(b"CLEXPEC2" + struct.pack("<II", n, 0))
            for i in range(n):
                s, e = bool(sup[i]), bool(exh[i])
                valve = 1 if s and not e else 2 if e and not s else 0 if not (s or e) else 255
                f.write(struct.pack("<BBBBdd", valve, int(mode[i]), int(code[i]), 1 if fault[i] else 0,
                                    float(res["velocity_est"][i]), float(res["x3_est"][i])))
        (out / f"case{k}.txt").write_text(name + "\n")
        print(f"  recorded trace{k}: {n} samples", flush=True)


def main(argv=None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    if len(args) != 2:
        print(__doc__.split("\n\n")[0], file=sys.stderr)
        return 2
    record(Path(args[0]), int(args[1]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
