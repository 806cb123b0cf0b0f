//! Benchmarks of the JIT backend (`codegen::jit`) against the code generated at build time.
//!
//! Run with `cargo bench --bench jit`. Two measurements, each against a baseline timed in the same
//! process, because these machines are noisy:
//!
//! 1. One right-hand side evaluation of `fc_bench`, `chain_sprocket` at n = 1730 and
//!    `afc_fluid_coupling` (1730 chain elements): the JIT's machine code against the generated
//!    Rust (and the interpreter, for scale), interleaved runs, median of many repetitions, at the
//!    initial state moved a little. Target: the JIT within 1.5x of the generated code.
//! 2. The JIT's compile time of `afc_fluid_coupling` at chain.n = 10 and 100 000 (the model's
//!    flattening and sparsity analysis beside it, which the interpreter needs as well). Target:
//!    under 1 s, the same at both sizes.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use codegen::interp::{Interpreted, ParamValues};
use codegen::jit::Jitted;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn interpreted(name: &str) -> Interpreted {
    let path = Path::new("models").join(format!("{name}.model"));
    let c = codegen::compile_file(&path).expect("compiles");
    Interpreted::new(c.model).expect("structure")
}

fn rhs_row(name: &str, sets: &[(&str, f64)]) {
    let m = interpreted(name);
    let mut p: ParamValues = m.default_params();
    let mut g = generated::by_name(name).expect("compiled in");
    for (k, v) in sets {
        m.set_param(&mut p, k, None, *v).expect("parameter");
        g.set(k, None, *v).expect("parameter");
    }
    let j = Jitted::new(&m).expect("the JIT compiles it");
    let n = m.n_states(&p);
    let mut x = vec![0.0; n];
    m.initial_state(&p, &mut x);
    for (i, v) in x.iter_mut().enumerate() {
        *v += 1e-7 * ((i as f64) * 0.37).sin();
    }
    let u: Vec<f64> = m.model.inputs.iter().map(|i| i.default).collect();
    let (mut dj, mut dg, mut di) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    j.rhs(0.1, &x, &u, &p, &mut dj);
    g.rhs(0.1, &x, &u, &mut dg);
    m.rhs(0.1, &x, &u, &p, &mut di);
    let scale = dg.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let diff = dj.iter().zip(&dg).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(diff <= 1e-12 * scale.max(1.0), "{name}: the JIT computes something else: {diff:e}");
    // Enough repetitions for about 2 ms per sample.
    let s = Instant::now();
    g.rhs(0.1, &x, &u, &mut dg);
    let one = s.elapsed().as_secs_f64().max(1e-8);
    let reps = ((2e-3 / one) as usize).clamp(10, 100_000);
    let (mut tj, mut tg, mut ti) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..31 {
        let s = Instant::now();
        for _ in 0..reps {
            j.rhs(0.1, black_box(&x), black_box(&u), black_box(&p), black_box(&mut dj));
        }
        tj.push(s.elapsed() / reps as u32);
        let s = Instant::now();
        for _ in 0..reps {
            g.rhs(0.1, black_box(&x), black_box(&u), black_box(&mut dg));
        }
        tg.push(s.elapsed() / reps as u32);
        if round % 3 == 0 {
            let s = Instant::now();
            for _ in 0..reps.div_ceil(10) {
                m.rhs(0.1, black_box(&x), black_box(&u), black_box(&p), black_box(&mut di));
            }
            ti.push(s.elapsed() / reps.div_ceil(10) as u32);
        }
    }
    let (mj, mg, mi) = (median(tj), median(tg), median(ti));
    println!(
        "{name:<20} {n:>6} states  rhs: jit {:>9.3} us, generated {:>9.3} us, interpreter {:>9.3} us; jit / generated {:.2}",
        mj.as_secs_f64() * 1e6,
        mg.as_secs_f64() * 1e6,
        mi.as_secs_f64() * 1e6,
        mj.as_secs_f64() / mg.as_secs_f64()
    );
}

fn compile_time(n: usize) -> (Duration, Duration) {
    let text = std::fs::read_to_string("models/afc_fluid_coupling.model").expect("run from the workspace");
    let start = Instant::now();
    let c = codegen::compile_str("models/afc_fluid_coupling.model", &text, Path::new("models"))
        .expect("compiles");
    let m = Interpreted::new(c.model).expect("structure");
    let mut p = m.default_params();
    m.set_param(&mut p, "chain.n", None, n as f64).expect("chain.n");
    let front = start.elapsed();
    let start = Instant::now();
    let j = Jitted::new(&m).expect("the JIT compiles it");
    let jit = start.elapsed();
    // One evaluation at this size, so that the compiled code is known to run at it.
    let len = m.n_states(&p);
    let (mut x, mut dx) = (vec![0.0; len], vec![0.0; len]);
    j.initial_state(&p, &mut x);
    let u: Vec<f64> = m.model.inputs.iter().map(|i| i.default).collect();
    j.rhs(0.0, &x, &u, &p, &mut dx);
    assert!(dx.iter().all(|v| v.is_finite()), "a finite rhs at n = {n}");
    (front, jit)
}

fn main() {
    std::env::set_current_dir(env!("CARGO_MANIFEST_DIR")).expect("workspace");
    rhs_row("fc_bench", &[]);
    rhs_row("chain_sprocket", &[("n", 1730.0)]);
    rhs_row("afc_fluid_coupling", &[]);
    for n in [10, 100_000] {
        let (mut f, mut t) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            let (a, b) = compile_time(n);
            f.push(a);
            t.push(b);
        }
        println!(
            "afc_fluid_coupling chain.n = {n:>6}: JIT compile {:>8.1} ms (flatten and analyse before it: {:.1} ms), median of 5",
            median(t).as_secs_f64() * 1e3,
            median(f).as_secs_f64() * 1e3
        );
    }
}
