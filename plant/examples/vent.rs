use clutch_plant::*;
fn main() {
    for x0 in [0.003, 0.006, 0.012] {
    let mut pl = Plant::new(Params::default(), Init::AtRest{x1:x0}, 0.0).unwrap();
    pl.set_valves(false, true);
    let mut last = pl.contact();
    for i in 0..2000 { pl.advance(1e-3).unwrap(); if pl.contact()!=last { println!("x0 {x0} t {} {:?} p-P0 {}", pl.time(), pl.contact(), pl.pressure()-pl.params().P0); last=pl.contact(); }
      if i%50==0 && i < 400 { println!("  {} {:.6}mm v {:.3e} p-P0 {:.1} mdot {:.3e}", pl.time(), pl.x1()*1e3, pl.x2(), pl.pressure()-1.095e5, pl.mass_flow()); } }
    println!("end p-P0 {}", pl.pressure()-pl.params().P0);
    }
}
