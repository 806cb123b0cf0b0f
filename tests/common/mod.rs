//! Helpers shared by the integration tests: a small deterministic random generator and the loading
//! of a model both ways (interpreted at run time, and compiled in by `generated`).

#![allow(dead_code)]

pub mod chain;
pub mod events;
pub mod jacobian;

use std::path::{Path, PathBuf};

use codegen::interp::{Interpreted, ParamValues};

/// A xorshift generator: deterministic, so a failing case can be rerun.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in [0, 1).
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// A path given relative to the workspace, made absolute, so that no test depends on the process's
/// working directory.
pub fn workspace_path(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// Text the compiler printed, with the workspace prefix taken out of every path in it: the paths as a
/// user in the workspace gives them.
pub fn workspace_relative(text: &str) -> String {
    text.replace(&format!("{}/", env!("CARGO_MANIFEST_DIR")), "")
}

pub fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// Every model file, sorted.
pub fn model_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(models_dir())
        .expect("models/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .collect();
    v.sort();
    v
}

pub fn interpret(path: &Path) -> Interpreted {
    let c =
        codegen::compile_file(path).unwrap_or_else(|e| panic!("{} does not compile:\n{e}", path.display()));
    Interpreted::new(c.model).expect("structure")
}

/// Parameters of the interpreted model with the given overrides.
pub fn params_with(m: &Interpreted, sets: &[(&str, f64)]) -> ParamValues {
    let mut p = m.default_params();
    for (name, v) in sets {
        m.set_param(&mut p, name, None, *v).expect("parameter exists");
    }
    p
}

/// `|a - b| <= rel * max(|a|, |b|) + abs`.
pub fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + abs
}

/// A compiled model by name.
pub fn model(name: &str) -> Box<dyn generated::Model> {
    generated::by_name(name).unwrap_or_else(|| panic!("`{name}` is compiled into `generated`"))
}

/// The index of a compiled model's state.
pub fn state(m: &dyn generated::Model, name: &str) -> usize {
    m.states().iter().position(|s| s.name == name).unwrap_or_else(|| panic!("{}: no state {name}", m.name()))
}

/// The index of a compiled model's input.
pub fn input(m: &dyn generated::Model, name: &str) -> usize {
    m.inputs().iter().position(|s| s.name == name).unwrap_or_else(|| panic!("{}: no input {name}", m.name()))
}

/// The outputs at a point, looked up by name.
pub fn outputs(m: &dyn generated::Model, t: f64, x: &[f64], u: &[f64]) -> impl Fn(&str) -> f64 {
    let mut y = vec![0.0; m.outputs().len()];
    m.eval_outputs(t, x, u, &mut y);
    let names: Vec<&'static str> = m.outputs().iter().map(|o| o.name).collect();
    move |name: &str| y[names.iter().position(|n| *n == name).unwrap_or_else(|| panic!("no output {name}"))]
}

/// Inputs by name, the rest at their defaults.
pub fn inputs(m: &dyn generated::Model, set: &[(&str, f64)]) -> Vec<f64> {
    let mut u: Vec<f64> = m.inputs().iter().map(|i| i.default).collect();
    for (name, v) in set {
        u[input(m, name)] = *v;
    }
    u
}

/// One classical RK4 step of a compiled model, with the inputs evaluated at the stage times.
pub fn rk4_step(
    m: &dyn generated::Model,
    t: f64,
    x: &[f64],
    u: &dyn Fn(f64) -> Vec<f64>,
    h: f64,
) -> Vec<f64> {
    let n = x.len();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    m.rhs(t, x, &u(t), &mut k1);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    m.rhs(t + 0.5 * h, &tmp, &u(t + 0.5 * h), &mut k2);
    for i in 0..n {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    m.rhs(t + 0.5 * h, &tmp, &u(t + 0.5 * h), &mut k3);
    for i in 0..n {
        tmp[i] = x[i] + h * k3[i];
    }
    m.rhs(t + h, &tmp, &u(t + h), &mut k4);
    (0..n).map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).collect()
}

/// A model file with an analytic solution, `x(t) = x0 exp(-a t)`, for the integrator and command
/// tests that load a model file at run time.
pub const DECAY: &str = r#"
model decay "exponential decay" {
    param a: 1/s = 2 "rate"
    param x0: 1 = 1 "initial value"
    state x: 1 = x0 "value"
    der(x) = -a*x
    output y: 1 = x "the value"
}
"#;

/// A model file whose state is the integral of its input, `y(t) = integral of u`, for the command
/// tests that give inputs and flags.
pub const INTEG: &str = r#"
model integ "integral of the input" {
    input u: 1 = 0 "integrand"
    state y: s = 0 "integral"
    der(y) = u
    output y_out: s = y "integral"
}
"#;

/// A mass on a spring, `omega = sqrt(k/m) = 10 rad/s`: its Jacobian `[[0, 1], [-100, 0]]` has the
/// eigenvalues `+-10i`, so the spectral radius is 10 1/s exactly; Verlet's stability bound is
/// `2/omega` = 0.2 s and RK4's `2.785/omega` = 0.2785 s.
pub const SPRING: &str = r#"
model spring "a mass on a spring" {
    param m: kg = 1 "mass"
    param k: N/m = 100 "stiffness"
    state x: m = 0.1 "position"
    state v: m/s = 0 "velocity"
    der(x) = v
    der(v) = -k*x/m
    output x_out: m = x "position"
}
"#;

/// Runs the `afc` binary in `dir`.
pub fn afc(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the afc binary runs")
}

/// The slip at which the steady-state equivalent circuit of Table 6.2 (docs/physics.md §2) gives the
/// torque `t_e` on its stable side. With the stator replaced by its Thevenin equivalent (V_th, R_th +
/// jX_th), T = 3 V_th^2 a/((R_th + a)^2 + X^2)/w_sync with a = R_r/s and X = X_th + X_lr, a quadratic
/// in a whose larger root is the small slip; exact, not a small-slip approximation.
pub fn motor_slip_at_torque(t_e: f64) -> f64 {
    let (r_s, x_ls, r_r, x_lr, x_m): (f64, f64, f64, f64, f64) = (0.069, 0.869, 0.232, 0.829, 41.28);
    let v = 3300.0 / 3f64.sqrt();
    let w_sync = 50.0 * std::f64::consts::PI;
    let d = r_s * r_s + (x_ls + x_m).powi(2);
    let v_th2 = v * v * x_m * x_m / d;
    let (nr, ni) = (-x_m * x_ls, x_m * r_s);
    let r_th = (nr * r_s + ni * (x_ls + x_m)) / d;
    let x_th = (ni * r_s - nr * (x_ls + x_m)) / d;
    let x = x_th + x_lr;
    // t w a^2 + (2 t w R_th - 3 V_th^2) a + t w (R_th^2 + X^2) = 0
    let (qa, qb, qc) =
        (t_e * w_sync, 2.0 * t_e * w_sync * r_th - 3.0 * v_th2, t_e * w_sync * (r_th * r_th + x * x));
    let a = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    r_r / a
}

/// The reduced sizes every whole-model check uses (Jacobian against finite differences, generated
/// against interpreted against JIT-compiled code), so that dense matrices stay small: the chains
/// get 12 or 40 elements, and every conveyor model a 40-element chain. A conveyor model missing here
/// would be checked with its 1730 elements, a dense 5000-square Jacobian and gigabytes of finite
/// differences (tests/models.rs refuses more than 1000 states).
pub fn reduced_size(name: &str) -> Vec<(&'static str, f64)> {
    match name {
        "chain" => vec![("n", 12.0)],
        "chain_sprocket" => vec![("n", 40.0)],
        "afc_fluid_coupling" | "afc_cst" | "afc_fc_2p2" | "afc_fc_tl" => vec![("chain.n", 40.0)],
        _ => vec![],
    }
}

/// [`reduced_size`] with the engagement ramp widened from 50 mm to 0.4 m (below L_w/2), for the
/// checks against finite differences: they step 1e-6 of a position (about 1e-4 m), and their
/// truncation error over the smoothstep's curvature, (h/L_eng)^2, is 4e-6 at 50 mm, at the
/// tolerance.
pub fn reduced(name: &str) -> Vec<(&'static str, f64)> {
    let mut sets = reduced_size(name);
    match name {
        "chain_sprocket" => sets.push(("L_eng", 0.4)),
        "afc_fluid_coupling" | "afc_cst" | "afc_fc_2p2" | "afc_fc_tl" => sets.push(("chain.L_eng", 0.4)),
        _ => {}
    }
    sets
}

/// The `afc` binary of this build, as a command to add arguments to.
pub fn afc_command() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
}

/// A finished command's standard output and error, for failure messages.
pub fn text(o: &std::process::Output) -> String {
    format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The (time, value) rows of one column of a `signals.csv` text.
pub fn column(csv: &str, header: &str) -> Vec<(f64, f64)> {
    let mut lines = csv.lines();
    let names: Vec<&str> = lines.next().expect("header").split(',').collect();
    let k =
        names.iter().position(|n| *n == header).unwrap_or_else(|| panic!("no column {header} in {names:?}"));
    lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
            (f[0], f[k])
        })
        .collect()
}

/// Runs the scenario file `path` through the library with its result folder at `out`, expecting
/// it to fail: the error's text. A failing scenario must leave no result folder.
pub fn scenario_error(test: &str, path: &Path, out: &Path) -> String {
    let e = match afc::run::run_scenario(
        path.to_str().expect("utf-8"),
        Default::default(),
        Some(out),
        afc::run::ProgressMode::Hidden,
    ) {
        Ok(_) => panic!("{test}: the scenario ran, but it should not"),
        Err(e) => e.to_string(),
    };
    assert!(!out.exists(), "a bad scenario wrote a result");
    e
}
