//! Many instances at once (canBeInstantiatedOnlyOncePerProcess = false): 64 controller and 64
//! actuator instances, stepped concurrently from 4 threads (16 closed-loop pairs each, every pair
//! with its own set point and start), must give bit-identical results to the same 64 runs one
//! after another. Any shared mutable state in the layer or the models (a static, a global RNG,
//! a logger mix-up between instances) would show as a difference or as a message in the wrong sink.

mod common;

use common::*;

const PAIRS: usize = 64;
const THREADS: usize = 4;
const STEPS: u64 = 400;
const H: f64 = 1e-3;

/// Pair k: start position and set point step, spread over the stroke.
fn scenario(k: usize) -> (f64, f64) {
    let start = 0.004 + 0.0003 * k as f64; // 4 .. 22.9 mm
    let target = 0.022 - 0.00025 * k as f64; // 22 .. 6.25 mm
    (start, target)
}

/// Runs pair k for STEPS steps; returns the final outputs (bits) and a hash of the whole trace.
fn run(pair: &mut Pair, k: usize) -> (Vec<u64>, u64) {
    let (_, target) = scenario(k);
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for i in 0..STEPS {
        let r = if i < 20 { scenario(k).0 } else { target };
        let s = pair.step(i, H, r);
        for x in [s.position_true.to_bits(), u64::from(s.supply), u64::from(s.exhaust)] {
            hash = (hash ^ x).wrapping_mul(0x1000_0000_01b3);
        }
    }
    (pair.output_bits(), hash)
}

#[test]
fn sixty_four_pairs_concurrently_equal_sequential() {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));

    // Sequential: one pair at a time.
    let t0 = std::time::Instant::now();
    let sequential: Vec<(Vec<u64>, u64)> = (0..PAIRS)
        .map(|k| {
            let (start, _) = scenario(k);
            let mut pair = Pair::new(&c, &p, &format!("seq{k}"), start, start);
            run(&mut pair, k)
        })
        .collect();
    let t_seq = t0.elapsed();

    // Concurrent: all 128 instances alive at once, 4 threads, each stepping its 16 pairs in
    // lock-step (interleaved calls into different instances of the same library).
    let t0 = std::time::Instant::now();
    let mut concurrent: Vec<Option<(Vec<u64>, u64)>> = vec![None; PAIRS];
    let mut log_ok = true;
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..THREADS)
            .map(|t| {
                let (c, p) = (&c, &p);
                s.spawn(move || {
                    let ks: Vec<usize> = (0..PAIRS).filter(|k| k % THREADS == t).collect();
                    let mut pairs: Vec<Pair> = ks
                        .iter()
                        .map(|&k| {
                            let (start, _) = scenario(k);
                            Pair::new(c, p, &format!("par{k}"), start, start)
                        })
                        .collect();
                    let mut hashes = vec![0xcbf2_9ce4_8422_2325u64; ks.len()];
                    for i in 0..STEPS {
                        for (j, (&k, pair)) in ks.iter().zip(pairs.iter_mut()).enumerate() {
                            let (start, target) = scenario(k);
                            let smp = pair.step(i, H, if i < 20 { start } else { target });
                            for x in [smp.position_true.to_bits(), u64::from(smp.supply), u64::from(smp.exhaust)] {
                                hashes[j] = (hashes[j] ^ x).wrapping_mul(0x1000_0000_01b3);
                            }
                        }
                    }
                    // Each instance's error goes to its own sink, under its own name.
                    let mut ok = true;
                    for pair in &pairs {
                        for inst in [&pair.ctrl, &pair.plant] {
                            let n = inst.sink.len();
                            assert_eq!(inst.do_step(-1.0, H), ERROR);
                            let new = inst.sink.since(n);
                            ok &= new.iter().filter(|l| l.status == ERROR).count() == 1 && new.iter().all(|l| l.instance == inst.name);
                            ok &= inst.sink.all().iter().all(|l| l.instance == inst.name);
                        }
                    }
                    let results: Vec<(usize, (Vec<u64>, u64))> =
                        ks.iter().zip(&pairs).zip(hashes).map(|((&k, pair), hsh)| (k, (pair.output_bits(), hsh))).collect();
                    (results, ok)
                })
            })
            .collect();
        for h in handles {
            let (results, ok) = h.join().expect("worker thread panicked");
            log_ok &= ok;
            for (k, r) in results {
                concurrent[k] = Some(r);
            }
        }
    });
    let t_par = t0.elapsed();

    let mut differ = Vec::new();
    for k in 0..PAIRS {
        let c = concurrent[k].as_ref().unwrap();
        if c != &sequential[k] {
            differ.push(k);
        }
    }
    // The scenarios really differ from each other (the comparison is not trivially equal).
    let distinct: std::collections::HashSet<u64> = sequential.iter().map(|(_, h)| *h).collect();
    println!(
        "{PAIRS} closed-loop pairs x {STEPS} steps: sequential {:.2} s, {THREADS} threads {:.2} s; \
         {} distinct traces; bit-identical: {}",
        t_seq.as_secs_f64(),
        t_par.as_secs_f64(),
        distinct.len(),
        differ.is_empty()
    );
    assert!(distinct.len() > PAIRS / 2, "the scenarios should give different traces");
    assert!(differ.is_empty(), "concurrent runs differ from sequential ones for pairs {differ:?}");
    assert!(log_ok, "a log line reached the wrong sink or carried the wrong instance name");
}

/// Instantiating and freeing from many threads at once (no shared registry to corrupt).
#[test]
fn concurrent_instantiate_and_free() {
    let (c, p) = (Loaded::new(CONTROLLER), Loaded::new(ACTUATOR));
    std::thread::scope(|s| {
        for t in 0..THREADS {
            let (c, p) = (&c, &p);
            s.spawn(move || {
                for k in 0..100 {
                    let l = if (t + k) % 2 == 0 { c } else { p };
                    let i = l.inst(&format!("t{t}k{k}"));
                    i.must("setup", i.setup(0.0, None));
                    i.must("enter", i.enter_init());
                    i.must("exit", i.exit_init());
                    i.must("step", i.do_step(0.0, H));
                    let mut st = i.get_state();
                    let bytes = i.serialize(st);
                    let (s2, mut st2) = i.deserialize(&bytes);
                    i.must("deserialize", s2);
                    i.must("free", i.free_state(&mut st));
                    i.must("free", i.free_state(&mut st2));
                }
            });
        }
    });
    println!("{THREADS} threads x 100 instantiate/init/step/state/free cycles: no error");
}
