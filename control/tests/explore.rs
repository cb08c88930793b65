mod sim;
use clutch_control::*;

#[test]
#[ignore]
fn explore() {
    let cfg = Config::default();
    let p = cfg.params;
    println!("rest levels 0.1mm {:?}", deactivation::rest_offset_levels(&p, 0.1e-3, 251));
    for d in [100.0, 300.0, 500.0, 1000.0] {
        let mut q = p; q.delta = d;
        let e: Vec<f64> = [0.0, 0.005, 0.01, 0.015, 0.025].iter().map(|&x| eps::compute_eps(&q, x)).collect();
        // rest band: offset where V1(rest offset) = eps, at 13 mm
        let xr = 0.013; let e13 = eps::compute_eps(&q, xr);
        let mut band = 0.0; 
        for i in 1..2000 { let dd = i as f64 * 1e-6; let x1 = xr + dd; let z = local::z(&q, x1, 0.0, model::x3_star(&q, x1), xr); if local::V1(&q, &z) > e13 { band = dd; break; } }
        println!("delta {d}: eps {:?} restband@13mm {:.3} mm", e, band*1e3);
        for law in [Law::Combined] {
            for (x0, xr) in [(0.010, 0.013), (0.010, 0.007), (0.002, 0.020), (0.020, 0.005)] {
                let mut c = cfg; c.law = law; c.params.delta = d;
                let r = sim::simulate(&c, x0, xr, 1.0, 1);
                let s = sim::summarize(&r, xr, 0.5);
                println!("  {law:?} {x0}-> {xr}: reach {:?} steady {:.3} mm hold_sw {} total {} local {}", s.t_reach, s.steady_err*1e3, s.hold_switches, s.total_switches, s.local_samples);
            }
        }
    }
}
