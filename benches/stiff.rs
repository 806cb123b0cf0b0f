//! Benchmark of the stiff method (`rodas`, src/solve/rodas.rs) against the thesis' fixed-step RK4 at
//! 1e-5 s and the explicit adaptive method, measured in one process:
//!
//! - the decoupled fluid coupling drive's start-up (scenarios/fc_bench_startup.toml, 30 s);
//! - the coupled conveyor (scenarios/afc_fc_startup.toml, full chain of 1730 elements), the first
//!   2 s of its start-up.
//!
//! For each run: wall time, right-hand side and Jacobian evaluations, steps, rejected steps, LU
//! factorisations and the peak of one output (T_e for the drive, T_max for the conveyor), with its
//! deviation from the RK4 run. Run with `cargo bench --bench stiff`.
//!
//! Environment (for longer measurements): `AFC_STIFF_SCENARIO=NAME` runs only that scenario,
//! `AFC_STIFF_T_END=SECONDS` sets its horizon, `AFC_STIFF_METHODS="rk4:1e-5 rodas:1e-6:1e-6"`
//! picks the methods (`rk4:STEP`, `verlet:STEP`, `adaptive:RTOL:ATOL`, `rodas:RTOL:ATOL`), and
//! `AFC_STIFF_PEAK=OUTPUT` the output whose peak is compared.

use std::path::Path;
use std::time::Instant;

use afc::scenario::{load, prepare, Overrides};
use afc::solve::{integrate, Adaptive, Method, Outcome};

struct Run {
    label: String,
    wall: f64,
    /// CPU time of the process during the run (Linux; NaN elsewhere), which a loaded machine
    /// inflates less than the wall time.
    cpu: f64,
    out: Outcome,
    peak: f64,
    t_peak: f64,
}

/// The process's user and system CPU time in seconds, from /proc/self/stat (clock ticks of 10 ms).
fn cpu_time() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |k: usize| f.get(k).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    // Fields 14 and 15 of the file (utime, stime) are 11 and 12 after the command name.
    (tick(11) + tick(12)) / 100.0
}

fn parse_method(text: &str) -> Method {
    let parts: Vec<&str> = text.split(':').collect();
    let num = |k: usize, d: f64| parts.get(k).map_or(d, |v| v.parse().expect("a number"));
    match parts[0] {
        "rk4" => Method::Rk4 { step: num(1, 1e-5) },
        "verlet" => Method::Verlet { step: num(1, 1e-4) },
        "adaptive" => {
            Method::Adaptive(Adaptive { rtol: num(1, 1e-6), atol: num(2, 1e-8), ..Adaptive::default() })
        }
        "rodas" => Method::Rodas(Adaptive { rtol: num(1, 1e-6), atol: num(2, 1e-8), ..Adaptive::default() }),
        other => panic!("unknown method {other}"),
    }
}

fn label(m: &Method) -> String {
    match m {
        Method::Rk4 { step } | Method::Verlet { step } => format!("{} {step:e}", m.name()),
        Method::Adaptive(a) | Method::Rodas(a) => format!("{} {:e}/{:e}", m.name(), a.rtol, a.atol),
    }
}

fn run(scenario: &str, t_end: f64, method: Method, peak_of: &str) -> Run {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{scenario}.toml"));
    let (file, source) = load(&path).expect("the scenario loads");
    let mut p = prepare(file, source, Overrides { t_end: Some(t_end), ..Overrides::default() })
        .expect("the scenario is valid");
    p.settings.method = method.clone();
    let k = p.system.output_names().iter().position(|n| n == peak_of).expect("the peak output exists");
    let mut y = vec![0.0; p.system.output_names().len()];
    let (mut peak, mut t_peak) = (f64::MIN, 0.0);
    let x0 = p.x0.clone();
    let start = Instant::now();
    let cpu0 = cpu_time();
    let out = integrate(
        p.system.as_mut(),
        &p.inputs,
        &x0,
        &p.settings,
        &mut |s, t, x, u| {
            s.outputs(t, x, u, &mut y);
            if y[k] > peak {
                peak = y[k];
                t_peak = t;
            }
        },
        &mut |_| {},
    )
    .unwrap_or_else(|e| panic!("{scenario} with {}: {e}", label(&method)));
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu_time() - cpu0;
    Run { label: label(&method), wall, cpu, out, peak, t_peak }
}

fn report(scenario: &str, t_end: f64, peak_of: &str, runs: &[Run]) {
    println!("{scenario}, {t_end} s simulated; peak of {peak_of}:");
    let base = &runs[0];
    for r in runs {
        let s = &r.out.stats;
        println!(
            "  {:<24} {:>8.2} s wall, {:>8.2} s CPU ({:>6.2} x {} in CPU time; {:.3} CPU s per simulated s)  steps {:>8} rejected {:>6} rhs {:>9} jac {:>7} LU {:>7}  peak {:.6e} at {:.4} s ({:+.3} % vs first)",
            r.label,
            r.wall,
            r.cpu,
            base.cpu / r.cpu,
            base.label,
            r.cpu / t_end,
            s.steps,
            s.rejected,
            s.rhs_evals,
            s.jac_evals,
            s.lu_factorisations,
            r.peak,
            r.t_peak,
            100.0 * (r.peak - base.peak) / base.peak.abs()
        );
    }
}

/// The cost of one factorisation and one solve of the conveyor's iteration matrix at the initial
/// state (full chain), and of one Jacobian and one right-hand side evaluation.
fn lu_timing() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    use afc::solve::Side;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/afc_fc_startup.toml");
    let (file, source) = load(&path).expect("the scenario loads");
    let p = prepare(file, source, Overrides::default()).expect("the scenario is valid");
    let n = p.system.n_states();
    let (rp, ci) = p.system.jacobian_pattern();
    let mut u = vec![0.0; p.system.input_names().len()];
    p.inputs.eval(0.0, Side::Right, &mut u);
    let mut jac = vec![0.0; ci.len()];
    let t0 = Instant::now();
    let mut lu = afc::solve::sparse::Lu::analyse(n, &rp, &ci);
    let t_analyse = t0.elapsed().as_secs_f64();
    let reps = 200;
    let time = |f: &mut dyn FnMut()| {
        let s = Instant::now();
        for _ in 0..reps {
            f();
        }
        s.elapsed().as_secs_f64() / reps as f64
    };
    let t_jac = time(&mut || p.system.jacobian(0.0, &p.x0, &u, &mut jac));
    let mut dx = vec![0.0; n];
    let t_rhs = time(&mut || p.system.rhs(0.0, &p.x0, &u, &mut dx));
    let t_factor = time(&mut || lu.factor(4e3, &jac).expect("regular"));
    let mut b = vec![1.0; n];
    let t_solve = time(&mut || {
        b.iter_mut().for_each(|v| *v = 1.0);
        lu.solve(&mut b)
    });
    let subnormal = b.iter().filter(|v| v.is_subnormal()).count();
    let zeros = b.iter().filter(|v| **v == 0.0).count();
    println!(
        "  solution: {subnormal} subnormal, {zeros} zero values; min |x| {:e}",
        b.iter().map(|v| v.abs()).filter(|v| *v > 0.0).fold(f64::MAX, f64::min)
    );
    println!(
        "afc_fluid_coupling iteration matrix: {n} states, {} Jacobian entries, {}: analysis {:.1} ms, factorisation {:.0} us, solve {:.0} us; Jacobian {:.0} us, rhs {:.0} us",
        ci.len(),
        lu.describe(),
        t_analyse * 1e3,
        t_factor * 1e6,
        t_solve * 1e6,
        t_jac * 1e6,
        t_rhs * 1e6
    );
}

fn main() {
    if std::env::var("AFC_STIFF_SCENARIO").is_err() || std::env::var("AFC_STIFF_LU").is_ok() {
        lu_timing();
    }
    if std::env::var("AFC_STIFF_LU").is_ok() {
        return;
    }
    let only = std::env::var("AFC_STIFF_SCENARIO").ok();
    let t_over: Option<f64> =
        std::env::var("AFC_STIFF_T_END").ok().map(|v| v.parse().expect("AFC_STIFF_T_END is a number"));
    let methods_env = std::env::var("AFC_STIFF_METHODS").ok();
    let peak_env = std::env::var("AFC_STIFF_PEAK").ok();
    let cases: [(&str, f64, &str, &str); 2] = [
        ("fc_bench_startup", 30.0, "T_e", "rk4:1e-5 adaptive:1e-6:1e-8 rodas:1e-5:1e-6"),
        ("afc_fc_startup", 2.0, "T_max", "rk4:1e-5 rodas:1e-5:1e-6"),
    ];
    for (scenario, t_end, peak_of, methods) in cases {
        if only.as_deref().is_some_and(|o| o != scenario) {
            continue;
        }
        let t_end = t_over.unwrap_or(t_end);
        let methods = methods_env.as_deref().unwrap_or(methods);
        let peak_of = peak_env.as_deref().unwrap_or(peak_of);
        let runs: Vec<Run> =
            methods.split_whitespace().map(|m| run(scenario, t_end, parse_method(m), peak_of)).collect();
        report(scenario, t_end, peak_of, &runs);
    }
    if let Some(o) = only.as_deref().filter(|o| !cases.iter().any(|c| c.0 == *o)) {
        let t_end = t_over.expect("AFC_STIFF_T_END is needed for another scenario");
        let methods = methods_env.as_deref().unwrap_or("rk4:1e-5 rodas:1e-5:1e-6");
        let peak_of = peak_env.as_deref().unwrap_or("T_max");
        let runs: Vec<Run> =
            methods.split_whitespace().map(|m| run(o, t_end, parse_method(m), peak_of)).collect();
        report(o, t_end, peak_of, &runs);
    }
}
