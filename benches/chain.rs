//! Benchmarks of the model compiler and of the generated chain right-hand side.
//!
//! Run with `cargo bench --bench chain`. Two measurements, each quoted as a ratio against a baseline
//! timed in the same process, because these machines are noisy:
//!
//! 1. Compiling `models/chain.model` with `n = 10` and with `n = 100 000`: the time and the size of
//!    the generated code must not depend on `n` (the compiler emits loops, never unrolled elements).
//! 2. The generated `chain::rhs` at `n = 1730` against a hand-written Rust loop doing the same
//!    arithmetic (one tension per link, the loop closed by the cyclic index), interleaved runs,
//!    median of many repetitions.

use std::hint::black_box;
use std::time::{Duration, Instant};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn compile_chain(n: usize) -> (Duration, usize) {
    let text = std::fs::read_to_string("models/chain.model").expect("run from the workspace");
    let text = text.replace("param n: 1 = 1730", &format!("param n: 1 = {n}"));
    assert!(text.contains(&format!("= {n}")), "the chain's size parameter moved");
    let dir = std::path::Path::new("models");
    let start = Instant::now();
    let compiled = codegen::compile_str("models/chain.model", &text, dir).expect("compiles");
    let code = codegen::emit(&compiled).expect("emits");
    (start.elapsed(), code.len())
}

/// The hand-written reference: the same equations as models/chain.model, written as one would in
/// Rust, computing each link tension once.
fn hand_rhs(x: &[f64], p: &generated::chain::Params, dx: &mut [f64]) {
    let n = p.n as usize;
    let (xs, vs) = x.split_at(n);
    let (dxs, dvs) = dx.split_at_mut(n);
    let delta = p.F_pre / p.k;
    let tension = |e: f64, dv: f64| if e >= 0.0 { p.k * e + p.c * dv } else { 0.0 };
    // The last link closes the loop: e_n = x_1 - x_n + n delta.
    let t_last = tension(xs[0] - xs[n - 1] + n as f64 * delta, vs[0] - vs[n - 1]);
    let mut t_prev = t_last;
    for i in 0..n - 1 {
        let t = tension(xs[i + 1] - xs[i], vs[i + 1] - vs[i]);
        dxs[i] = vs[i];
        dvs[i] = (t - t_prev + p.F_ext[i]) / (p.m + p.m_load[i]);
        t_prev = t;
    }
    dxs[n - 1] = vs[n - 1];
    dvs[n - 1] = (t_last - t_prev + p.F_ext[n - 1]) / (p.m + p.m_load[n - 1]);
}

fn main() {
    std::env::set_current_dir(env!("CARGO_MANIFEST_DIR")).expect("workspace");
    let filter: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let _ = filter;

    // 1. Compile time and code size against n.
    let mut t10 = Vec::new();
    let mut t100k = Vec::new();
    let (mut size10, mut size100k) = (0, 0);
    for _ in 0..7 {
        let (t, s) = compile_chain(10);
        t10.push(t);
        size10 = s;
        let (t, s) = compile_chain(100_000);
        t100k.push(t);
        size100k = s;
    }
    let (m10, m100k) = (median(t10), median(t100k));
    println!("compile chain.model  n = 10:      {:>9.3} ms, {size10} bytes of Rust", m10.as_secs_f64() * 1e3);
    println!(
        "compile chain.model  n = 100000:  {:>9.3} ms, {size100k} bytes of Rust",
        m100k.as_secs_f64() * 1e3
    );
    println!(
        "compile time ratio (100000 / 10): {:.3}; code size difference: {} bytes",
        m100k.as_secs_f64() / m10.as_secs_f64(),
        size100k as i64 - size10 as i64
    );

    // 2. Generated rhs against the hand-written loop.
    let p = generated::chain::Params::default();
    let n = generated::chain::n_states(&p);
    let mut x = vec![0.0; n];
    generated::chain::initial_state(&p, &mut x);
    // A moving, slightly disturbed chain so that both branches of the tension are realistic.
    for (i, v) in x.iter_mut().enumerate() {
        *v += 1e-7 * ((i as f64) * 0.37).sin();
    }
    let u: Vec<f64> = generated::chain::INPUT_DEFAULTS.to_vec();
    let mut dx_gen = vec![0.0; n];
    let mut dx_hand = vec![0.0; n];
    generated::chain::rhs(0.0, &x, &u, &p, &mut dx_gen);
    hand_rhs(&x, &p, &mut dx_hand);
    let max_diff =
        dx_gen.iter().zip(&dx_hand).map(|(a, b)| (a - b).abs() / (1.0 + b.abs())).fold(0.0, f64::max);
    assert!(max_diff < 1e-9, "the hand-written loop computes something else: {max_diff:e}");
    let reps = 2000;
    let mut tg = Vec::new();
    let mut th = Vec::new();
    for _ in 0..41 {
        let s = Instant::now();
        for _ in 0..reps {
            generated::chain::rhs(0.0, black_box(&x), black_box(&u), black_box(&p), black_box(&mut dx_gen));
        }
        tg.push(s.elapsed() / reps);
        let s = Instant::now();
        for _ in 0..reps {
            hand_rhs(black_box(&x), black_box(&p), black_box(&mut dx_hand));
        }
        th.push(s.elapsed() / reps);
    }
    let (mg, mh) = (median(tg), median(th));
    println!(
        "chain rhs n = 1730  generated:    {:>9.3} us ({:.2} ns per element)",
        mg.as_secs_f64() * 1e6,
        mg.as_secs_f64() * 1e9 / 1730.0
    );
    println!(
        "chain rhs n = 1730  hand-written: {:>9.3} us ({:.2} ns per element)",
        mh.as_secs_f64() * 1e6,
        mh.as_secs_f64() * 1e9 / 1730.0
    );
    println!("generated / hand-written: {:.3}", mg.as_secs_f64() / mh.as_secs_f64());
}
