use clutch_plant::*;
use clutch_plant::sequence::*;
fn main() {
    let p = Params::default();
    let pat = record_bang_bang(&p, 0.006, 1e-3, 3.0, 1e-4, reference_with_stops).unwrap();
    let run = |sub: f64| {
        let mut q = p.clone(); q.substep = sub;
        let mut pl = Plant::new(q, Init::AtRest{x1:0.006}, 0.0).unwrap();
        let mut xs = vec![]; let mut pmin=f64::MAX; let mut pmax=0.0f64; let mut last=pl.contact(); let mut changes=vec![];
        replay(&mut pl, &pat, 1e-3, |pl| { xs.push(pl.x1()); pmin=pmin.min(pl.pressure()); pmax=pmax.max(pl.pressure());
            if pl.contact()!=last { changes.push((pl.time(), pl.contact())); last=pl.contact(); } }).unwrap();
        (xs, pmin, pmax, changes, pl.total_mass_in(), pl.x3())
    };
    let t0=std::time::Instant::now();
    let (a, pmin, pmax, ch, m, x3) = run(4e-5);
    println!("run {:?}", t0.elapsed());
    let (b, ..) = run(2e-5);
    let (c, ..) = run(1e-5);
    let d = |u:&Vec<f64>,v:&Vec<f64>| u.iter().zip(v).map(|(x,y)| (x-y).abs()).fold(0.0,f64::max);
    println!("20/10: {:e}  10/5: {:e}", d(&a,&b), d(&b,&c));
    println!("pmin-P0 {} PS-pmax {} changes {:?}", pmin-p.P0, p.PS-pmax, ch);
    println!("m {} x3 {} ", m, x3);
    let nsw = pat.windows(2).filter(|w| w[0]!=w[1]).count(); println!("switches {}", nsw);
    for i in (0..3000).step_by(100) { println!("{} {:.3}mm {:?}", i, b[i]*1e3, pat[i]); }
}
