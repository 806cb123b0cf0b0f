//! Benchmark of the decoupled fluid coupling drive start-up (scenario `fc_bench_startup`, 30 s
//! simulated): the thesis' fixed-step RK4 at 1e-5 s against the adaptive Dormand-Prince method, in
//! one process, on one core. Run with `cargo bench --bench drives`.
//!
//! Reported: wall time of each, the ratio, and the peak motor torque of each (sampled at the scenario's recording interval of 1e-3 s,
//! from the step ends for RK4 and from the dense output for the adaptive method) with the relative
//! difference. Targets (issue 3): RK4 under 3 s; adaptive at least 20x faster with the peak within
//! 0.5 %.

use std::path::Path;
use std::time::Instant;

use afc::scenario::{load, prepare, Overrides};
use afc::solve::{integrate, Adaptive, Method};

fn run(method: Method) -> (f64, f64, u64) {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fc_bench_startup.toml");
    let (file, source) = load(&path).expect("the built-in scenario loads");
    let mut p = prepare(file, source, Overrides::default()).expect("the scenario is valid");
    p.settings.method = method;
    let k = p.system.output_names().iter().position(|n| n == "T_e").expect("output T_e");
    let mut y = vec![0.0; p.system.output_names().len()];
    let mut peak = f64::MIN;
    let start = Instant::now();
    let outcome = integrate(
        p.system.as_mut(),
        &p.inputs,
        &p.x0.clone(),
        &p.settings,
        &mut |s, t, x, u| {
            s.outputs(t, x, u, &mut y);
            peak = peak.max(y[k]);
        },
        &mut |_| {},
    )
    .expect("the run succeeds");
    (start.elapsed().as_secs_f64(), peak, outcome.stats.rhs_evals)
}

fn main() {
    let (t_rk4, peak_rk4, n_rk4) = run(Method::Rk4 { step: 1e-5 });
    println!("fc_bench_startup, 30 s simulated");
    println!("  RK4 at 1e-5 s:           {t_rk4:>8.3} s wall, {n_rk4:>9} rhs evaluations, peak T_e {peak_rk4:.3} N m");
    for rtol in [1e-5, 1e-6, 1e-7] {
        let method = Method::Adaptive(Adaptive {
            rtol,
            atol: 1e-9,
            max_step: 0.05,
            initial_step: None,
            nominal: Vec::new(),
        });
        let (t, peak, n) = run(method);
        println!(
            "  adaptive rtol {rtol:.0e}:     {t:>8.3} s wall, {n:>9} rhs evaluations, peak T_e {peak:.3} N m; {:.1}x faster, peak differs by {:.2e}",
            t_rk4 / t,
            (peak - peak_rk4).abs() / peak_rk4.abs()
        );
    }
}
