//! `afc modes`: the natural frequencies of the chain from an eigen-analysis of the linearised model
//! (thesis §7.4.1, Table 7.2), against the analytic frequencies of the discrete ring and the
//! continuous-string estimate.
//!
//! Method. The model (by default the compiled `chain`, docs/physics.md §7) is linearised at its initial
//! state: pretensioned, at rest, every spacing stretched by `delta` so that every link is in tension.
//! The generated Jacobian is exact (symbolic), and its block `d der(v_i)/d x_j` is `-M^-1 K` for
//! the chain: `K` the stiffness matrix of the links in tension, `M` the element masses
//! `m + m_load[i]`. Scaled by the masses, `-M^(1/2) (M^-1 K) M^(-1/2) = -M^(-1/2) K M^(-1/2)` is
//! symmetric; its eigenvalues `lambda` (nalgebra's symmetric eigen-solver) are `-omega^2`, and
//! `f = sqrt(-lambda)/(2 pi)`. The closed ring has one zero (rigid-body) mode.
//!
//! Comparisons:
//! - the discrete ring of `n` equal masses `m` and springs `k`:
//!   `omega_j = 2 sqrt(k/m) sin(pi j/n)`, `j = 0..n/2`, each nonzero one twice (except `j = n/2`);
//! - the continuous string (the loop as a taut string of length `L`): wave speed
//!   `c = sqrt(k l/(m/l)) = l sqrt(k/m)` with `l = L/n`, and `f_j = j c/L`;
//! - the thesis' Table 7.2 (2.8, 5.6, ... 27.9 Hz; polygon frequency 5.4 Hz).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;

use super::AnalysisError;
use crate::output::write_atomically;
use crate::system::{open, parse_assignment, Assignment, System};

/// Table 7.2 of the thesis: the first ten "analytically determined" natural frequencies, Hz.
pub const THESIS_TABLE_7_2_HZ: [f64; 10] = [2.8, 5.6, 8.4, 11.3, 14.0, 16.8, 19.6, 22.3, 25.1, 27.9];
/// Table 7.2 of the thesis: the polygon frequency, Hz.
pub const THESIS_POLYGON_HZ: f64 = 5.4;
/// The loop length of docs/physics.md §7: `2 L_afc + 2 L_w` = 2*263 + 2*1.02 m (Table 6.3).
pub const THESIS_LOOP_LENGTH_M: f64 = 528.04;

/// What to analyse.
#[derive(Clone, Debug)]
pub struct ModesOptions {
    /// A compiled model name or a path to a .model file.
    pub model: String,
    /// `NAME=VALUE` overrides: parameters, or a state's initial value (`x[3]=0.1`).
    pub sets: Vec<String>,
    /// The loop length `L` for the continuous-string estimate; `None`: the model's `L_afc` and `L_w`
    /// if it has them, else [`THESIS_LOOP_LENGTH_M`].
    pub loop_length: Option<f64>,
    /// Relative model paths are taken from here.
    pub base_dir: PathBuf,
}

impl ModesOptions {
    pub fn new(model: &str) -> ModesOptions {
        ModesOptions {
            model: model.to_string(),
            sets: Vec::new(),
            loop_length: None,
            base_dir: PathBuf::from("."),
        }
    }
}

/// The result of the eigen-analysis.
#[derive(Clone, Debug)]
pub struct Modes {
    pub system: String,
    /// Number of elements.
    pub n: usize,
    /// The uniform element mass and link stiffness the analytic formulas use (parameters `m`, `k`).
    pub m: f64,
    pub k: f64,
    /// The element masses `m + m_load[i]` used to symmetrise.
    pub masses: Vec<f64>,
    /// True when every element has the same mass (the analytic ring formula applies).
    pub uniform: bool,
    /// Eigenvalues of `d der(v)/d x` in 1/s^2, ordered by frequency (the zero mode first).
    pub eigenvalues: Vec<f64>,
    /// All `n` natural frequencies, ascending, Hz.
    pub frequencies_hz: Vec<f64>,
    /// The analytic ring frequencies, ascending with their multiplicities, Hz.
    pub analytic_hz: Vec<f64>,
    /// Links (cyclic neighbour pairs) whose stiffness appears in the Jacobian, and their number.
    pub links_in_tension: usize,
    pub n_links: usize,
    /// The smallest link extension at the operating point, m (from the `x` states and `delta`), if
    /// the model has `F_pre` and `k`.
    pub min_extension: Option<f64>,
    /// `max |S - S^T| / max |S|` of the mass-scaled block before symmetrising.
    pub symmetry_residual: f64,
    /// `|lambda_0| / max |lambda|`: how close the smallest eigenvalue is to an exact zero.
    pub zero_mode_ratio: f64,
    /// The largest positive eigenvalue relative to `max |lambda|` (0 when none: the point is stable).
    pub positive_ratio: f64,
    /// Loop length, element length, wave speed of the continuous string.
    pub loop_length: f64,
    pub element_length: f64,
    pub wave_speed: f64,
    /// Time spent in the eigen-solver, s.
    pub solve_seconds: f64,
}

/// The analytic frequencies of a closed ring of `n` equal masses `m` and springs `k`, in Hz,
/// ascending with their multiplicities (`n` values, the zero mode first).
pub fn ring_frequencies(n: usize, k: f64, m: f64) -> Vec<f64> {
    let w0 = (k / m).sqrt();
    let mut f: Vec<f64> = (0..n)
        .map(|j| {
            // Each j in 0..n gives one mode; j and n-j have the same frequency.
            let jj = j.min(n - j) as f64;
            2.0 * w0 * (PI * jj / n as f64).sin() / (2.0 * PI)
        })
        .collect();
    f.sort_by(f64::total_cmp);
    f
}

/// The analytic frequencies of an open (free-free) chain of `n` equal masses and `n-1` springs, Hz:
/// `omega_j = 2 sqrt(k/m) sin(pi j/(2n))`, `j = 0..n-1` (the ring with one slack link).
pub fn open_chain_frequencies(n: usize, k: f64, m: f64) -> Vec<f64> {
    let w0 = (k / m).sqrt();
    (0..n).map(|j| 2.0 * w0 * (PI * j as f64 / (2.0 * n as f64)).sin() / (2.0 * PI)).collect()
}

impl Modes {
    /// Relative error of mode `i` against the ring formula; `None` for the zero mode or when the
    /// masses are not uniform.
    pub fn relative_error(&self, i: usize) -> Option<f64> {
        let a = *self.analytic_hz.get(i)?;
        if !self.uniform || a <= 0.0 {
            return None;
        }
        Some((self.frequencies_hz[i] - a).abs() / a)
    }

    /// The largest relative error over the nonzero modes among the lowest `count`.
    pub fn max_relative_error(&self, count: usize) -> f64 {
        (0..count.min(self.n)).filter_map(|i| self.relative_error(i)).fold(0.0, f64::max)
    }

    /// The distinct nonzero frequencies of the model, one per harmonic `j = 1, 2, ...` (the mean of
    /// each degenerate pair of the ring), up to `count` harmonics.
    pub fn harmonics(&self, count: usize) -> Vec<f64> {
        // After the zero mode the ring's frequencies come in pairs.
        let mut out = Vec::new();
        let mut i = 1;
        while out.len() < count && i < self.n {
            if i + 1 < self.n
                && (self.frequencies_hz[i + 1] - self.frequencies_hz[i]).abs()
                    <= 1e-6 * self.frequencies_hz[i].abs()
            {
                out.push(0.5 * (self.frequencies_hz[i] + self.frequencies_hz[i + 1]));
                i += 2;
            } else {
                out.push(self.frequencies_hz[i]);
                i += 1;
            }
        }
        out
    }

    /// The continuous-string estimate `j c/L`, Hz.
    pub fn string_frequency(&self, j: usize) -> f64 {
        j as f64 * self.wave_speed / self.loop_length
    }

    /// The least-squares fundamental of Table 7.2 (`sum j f_j / sum j^2`), Hz.
    pub fn thesis_fundamental() -> f64 {
        let (num, den) = THESIS_TABLE_7_2_HZ
            .iter()
            .enumerate()
            .fold((0.0, 0.0), |(a, b), (i, f)| (a + (i + 1) as f64 * f, b + ((i + 1) * (i + 1)) as f64));
        num / den
    }
}

fn param(sys: &dyn System, name: &str) -> Option<f64> {
    sys.get_param(name, None)
}

/// Applies `--set` overrides: size parameters first, then the other parameters; state overrides
/// are returned as (state index, value) to apply to the initial state.
fn apply_sets(sys: &mut dyn System, sets: &[String]) -> Result<Vec<(String, f64)>, AnalysisError> {
    let params = sys.params();
    let mut parsed = Vec::new();
    for text in sets {
        let a = parse_assignment(text, "`n=20` or `x[3]=0.1`")?;
        if !a.value.is_finite() {
            return Err(AnalysisError::Invalid(format!("--set `{text}`: the value must be finite")));
        }
        let is_size = params.iter().any(|p| p.name == a.name && p.is_size);
        parsed.push((is_size, a));
    }
    parsed.sort_by_key(|p| !p.0);
    let mut states = Vec::new();
    let state_bases: Vec<String> =
        sys.state_names().iter().map(|s| s.split('[').next().unwrap_or(s).to_string()).collect();
    for (_, a) in parsed {
        let Assignment { text, key, name, index, value } = a;
        if params.iter().any(|p| p.name == name) || params.is_empty() {
            sys.set_param(&name, index, value).map_err(|source| AnalysisError::Set { text, source })?;
        } else if state_bases.contains(&name) {
            states.push((key, value));
        } else {
            let names: Vec<String> = params.iter().map(|p| p.name.clone()).collect();
            return Err(AnalysisError::Invalid(format!(
                "--set `{text}`: `{}` has no parameter or state named `{name}`; its parameters are: {}",
                sys.name(),
                crate::output::format::list_names(&names)
            )));
        }
    }
    Ok(states)
}

/// Linearises the model at its initial state and computes its natural frequencies.
pub fn analyse(opts: &ModesOptions) -> Result<Modes, AnalysisError> {
    let (sys, x0) = operating_point(opts)?;
    let names = sys.state_names();
    // The position and speed states x[i], v[i].
    let xs = indices_of(&names, "x");
    let vs = indices_of(&names, "v");
    let n = xs.len();
    if n < 3 || vs.len() != n {
        return Err(AnalysisError::Invalid(format!(
            "`{}` must have array states x[1..n] (positions) and v[1..n] (speeds) with n >= 3; it has {} x and {} v",
            sys.name(),
            xs.len(),
            vs.len()
        )));
    }
    let m = param(sys.as_ref(), "m").ok_or_else(|| {
        AnalysisError::Invalid(format!(
            "`{}` has no parameter `m` (the element mass) to scale by",
            sys.name()
        ))
    })?;
    let k = param(sys.as_ref(), "k").ok_or_else(|| {
        AnalysisError::Invalid(format!("`{}` has no parameter `k` (the link stiffness)", sys.name()))
    })?;
    let masses = element_masses(sys.as_ref(), &names, &x0, n, m)?;
    let uniform = masses.iter().all(|&mi| (mi - m).abs() <= 1e-15 * m);
    let (s, symmetry_residual) = mass_scaled_stiffness(sys.as_ref(), &x0, &names, &xs, &vs, &masses)?;
    let links_in_tension = (0..n).filter(|&i| s[(i, (i + 1) % n)] != 0.0).count();
    let min_extension = match (param(sys.as_ref(), "F_pre"), k) {
        (Some(f), k) if k > 0.0 => {
            let delta = f / k;
            Some(
                (0..n)
                    .map(|i| {
                        let next = x0[xs[(i + 1) % n]];
                        next - x0[xs[i]] + if i == n - 1 { n as f64 * delta } else { 0.0 }
                    })
                    .fold(f64::INFINITY, f64::min),
            )
        }
        _ => None,
    };

    let start = std::time::Instant::now();
    let eig = s.symmetric_eigenvalues();
    let solve_seconds = start.elapsed().as_secs_f64();
    // Most negative lambda = highest frequency; order by frequency (lambda descending).
    let mut eigenvalues: Vec<f64> = eig.iter().copied().collect();
    eigenvalues.sort_by(|a, b| b.total_cmp(a));
    let lmax = eigenvalues.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let zero_mode_ratio = eigenvalues[0].abs() / lmax;
    let positive_ratio = eigenvalues.iter().filter(|&&l| l > 0.0).fold(0.0_f64, |a, &l| a.max(l)) / lmax;
    let frequencies_hz: Vec<f64> = eigenvalues.iter().map(|&l| (-l).max(0.0).sqrt() / (2.0 * PI)).collect();
    let analytic_hz = ring_frequencies(n, k, m);

    let loop_length = match opts.loop_length {
        Some(l) => l,
        None => match (param(sys.as_ref(), "L_afc"), param(sys.as_ref(), "L_w")) {
            (Some(a), Some(w)) => 2.0 * a + 2.0 * w,
            _ => THESIS_LOOP_LENGTH_M,
        },
    };
    if !(loop_length > 0.0 && loop_length.is_finite()) {
        return Err(AnalysisError::Invalid(format!(
            "--loop-length {loop_length}: must be a positive length in m"
        )));
    }
    let element_length = loop_length / n as f64;
    // c = sqrt(EA / (mass per length)) with EA = k l and mass per length m/l.
    let wave_speed = (k * element_length / (m / element_length)).sqrt();
    Ok(Modes {
        system: sys.name().to_string(),
        n,
        m,
        k,
        masses,
        uniform,
        eigenvalues,
        frequencies_hz,
        analytic_hz,
        links_in_tension,
        n_links: n,
        min_extension,
        symmetry_residual,
        zero_mode_ratio,
        positive_ratio,
        loop_length,
        element_length,
        wave_speed,
        solve_seconds,
    })
}

/// The system with the `--set` overrides applied and its initial state: the operating point the
/// model is linearised at.
fn operating_point(opts: &ModesOptions) -> Result<(Box<dyn System>, Vec<f64>), AnalysisError> {
    let mut sys = open(&opts.model, &opts.base_dir)?;
    let state_sets = apply_sets(sys.as_mut(), &opts.sets)?;
    sys.validate()?;
    let names = sys.state_names();
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    for (key, value) in &state_sets {
        let k = names.iter().position(|s| s == key).ok_or_else(|| {
            AnalysisError::Invalid(format!("--set `{key}={value}`: `{}` has no state `{key}`", sys.name()))
        })?;
        x0[k] = *value;
    }
    Ok((sys, x0))
}

/// The state indices of the array state `base`, `base[1]`, `base[2]`, ..., in index order.
fn indices_of(names: &[String], base: &str) -> Vec<usize> {
    let mut v: Vec<(usize, usize)> = names
        .iter()
        .enumerate()
        .filter_map(|(k, s)| {
            let (b, rest) = s.split_once('[')?;
            (b == base).then(|| rest.trim_end_matches(']').parse::<usize>().ok().map(|i| (i, k)))?
        })
        .collect();
    v.sort();
    v.into_iter().map(|(_, k)| k).collect()
}

/// The mass of each of the `n` elements at the operating point `x0`: `m + m_load[i]`.
fn element_masses(
    sys: &dyn System,
    names: &[String],
    x0: &[f64],
    n: usize,
    m: f64,
) -> Result<Vec<f64>, AnalysisError> {
    // The carried load is a parameter of `chain` and a state of `chain_sprocket` (its loading
    // dynamics): either way the mass of element i at the operating point is m + m_load[i].
    let load_states = indices_of(names, "m_load");
    let masses: Vec<f64> = (1..=n)
        .map(|i| {
            let load = match load_states.get(i - 1) {
                Some(&k) if load_states.len() == n => x0[k],
                _ => sys.get_param("m_load", Some(i)).unwrap_or(0.0),
            };
            m + load
        })
        .collect();
    if let Some(bad) = masses.iter().position(|&mi| !(mi > 0.0 && mi.is_finite())) {
        return Err(AnalysisError::Invalid(format!(
            "element {} has mass {} kg; every mass must be positive",
            bad + 1,
            masses[bad]
        )));
    }
    Ok(masses)
}

/// The symmetrised mass-scaled stiffness `S = D B D^-1` from the generated Jacobian at `x0`, with
/// `B = d der(v)/d x` and `D = diag(sqrt(m_i))`, and the relative asymmetry of `D B D^-1` before it
/// was symmetrised.
fn mass_scaled_stiffness(
    sys: &dyn System,
    x0: &[f64],
    names: &[String],
    xs: &[usize],
    vs: &[usize],
    masses: &[f64],
) -> Result<(DMatrix<f64>, f64), AnalysisError> {
    let n = xs.len();
    let u = sys.input_defaults();
    let (row_ptr, cols) = sys.jacobian_pattern();
    let mut values = vec![0.0; cols.len()];
    sys.jacobian(0.0, x0, &u, &mut values);
    let mut pos_of_x = vec![usize::MAX; names.len()];
    for (i, &s) in xs.iter().enumerate() {
        pos_of_x[s] = i;
    }
    let sq: Vec<f64> = masses.iter().map(|mi| mi.sqrt()).collect();
    let mut s = DMatrix::<f64>::zeros(n, n);
    for (i, &row) in vs.iter().enumerate() {
        for p in row_ptr[row]..row_ptr[row + 1] {
            let j = pos_of_x[cols[p]];
            if j != usize::MAX {
                s[(i, j)] = sq[i] * values[p] / sq[j];
            }
        }
    }
    let scale = s.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    if scale == 0.0 {
        return Err(AnalysisError::Invalid(format!(
            "the block d der(v)/d x of `{}` is zero at the initial state: no link is in tension",
            sys.name()
        )));
    }
    let mut asym: f64 = 0.0;
    for i in 0..n {
        for j in 0..i {
            asym = asym.max((s[(i, j)] - s[(j, i)]).abs());
        }
    }
    let symmetry_residual = asym / scale;
    if symmetry_residual > 1e-9 {
        return Err(AnalysisError::Invalid(format!(
            "the mass-scaled block d der(v)/d x is not symmetric (residual {symmetry_residual:.1e}): the model is not of the form M der(v) = -K x + ... with the masses m + m_load"
        )));
    }
    let st = s.transpose();
    Ok(((&s + &st) * 0.5, symmetry_residual))
}

fn opt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) => format!("{x:.prec$e}"),
        None => "-".to_string(),
    }
}

/// The comparison with Table 7.2, as numbers: model fundamental, thesis fundamental, their ratio,
/// and the stiffness and loop length that would give the thesis' fundamental.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThesisComparison {
    pub model_fundamental_hz: f64,
    pub string_fundamental_hz: f64,
    pub thesis_fundamental_hz: f64,
    pub ratio: f64,
    pub stiffness_for_thesis: f64,
    pub loop_length_for_thesis: f64,
    pub mass_for_thesis: f64,
}

impl Modes {
    pub fn thesis_comparison(&self) -> ThesisComparison {
        let f1 = self.harmonics(1).first().copied().unwrap_or(f64::NAN);
        let ft = Modes::thesis_fundamental();
        let ratio = ft / f1;
        ThesisComparison {
            model_fundamental_hz: f1,
            string_fundamental_hz: self.string_frequency(1),
            thesis_fundamental_hz: ft,
            ratio,
            // f ~ sqrt(k/m)/n at fixed n; f = c/L at fixed wave speed.
            stiffness_for_thesis: self.k * ratio * ratio,
            loop_length_for_thesis: self.loop_length / ratio,
            mass_for_thesis: self.m / (ratio * ratio),
        }
    }

    /// The printed report: the lowest `count` modes against the ring formula, then the harmonics
    /// against the string estimate and Table 7.2.
    pub fn report(&self, count: usize) -> String {
        let mut r = String::new();
        let count = count.min(self.n);
        r.push_str(&format!(
            "{}: n = {} elements, m = {} kg, k = {:.4e} N/m; linearised at the initial state (pretensioned, at rest)\n",
            self.system, self.n, self.m, self.k
        ));
        r.push_str(&format!(
            "  links in tension: {} of {}{}; mass-scaled block symmetric to {:.1e}; eigen-solve {:.2} s\n",
            self.links_in_tension,
            self.n_links,
            self.min_extension.map(|e| format!(" (smallest extension {e:.3e} m)")).unwrap_or_default(),
            self.symmetry_residual,
            self.solve_seconds
        ));
        r.push_str(&format!(
            "  zero (rigid-body) mode: |lambda_0|/max|lambda| = {:.1e}{}\n",
            self.zero_mode_ratio,
            if self.positive_ratio > 1e-12 {
                format!("; WARNING: positive eigenvalue {:.1e} (unstable)", self.positive_ratio)
            } else {
                String::new()
            }
        ));
        if !self.uniform {
            r.push_str(
                "  the element masses are not uniform (m_load): the analytic ring formula does not apply\n",
            );
        }
        r.push_str(&format!(
            "\n  lowest {count} modes vs the discrete ring 2 sqrt(k/m) sin(pi j/n)/(2 pi):\n"
        ));
        r.push_str("   mode   model [Hz]          ring formula [Hz]   relative error\n");
        for i in 0..count {
            r.push_str(&format!(
                "  {:>5}   {:<18.12} {:<18.12}  {}\n",
                i,
                self.frequencies_hz[i],
                self.analytic_hz[i],
                opt(self.relative_error(i), 2)
            ));
        }
        r.push_str(&format!(
            "  largest relative error over these modes {:.2e}; over all {} modes {:.2e}\n",
            self.max_relative_error(count),
            self.n,
            self.max_relative_error(self.n)
        ));
        let tc = self.thesis_comparison();
        r.push_str(&format!(
            "\n  continuous string: L = {:.2} m, l = L/n = {:.5} m, mass per length m/l = {:.2} kg/m, c = l sqrt(k/m) = {:.1} m/s\n",
            self.loop_length,
            self.element_length,
            self.m / self.element_length,
            self.wave_speed
        ));
        r.push_str(
            "   j   model (distinct) [Hz]   string j*c/L [Hz]   thesis Table 7.2 [Hz]   thesis/model\n",
        );
        let h = self.harmonics(10);
        for (j, f) in h.iter().enumerate() {
            let t = THESIS_TABLE_7_2_HZ.get(j).copied();
            r.push_str(&format!(
                "  {:>2}   {:<22.5} {:<19.5} {:<23} {}\n",
                j + 1,
                f,
                self.string_frequency(j + 1),
                t.map(|t| format!("{t:.1}")).unwrap_or_default(),
                t.map(|t| format!("{:.4}", t / f)).unwrap_or_default()
            ));
        }
        r.push_str(&format!(
            "  polygon frequency (Table 7.2): {THESIS_POLYGON_HZ} Hz (tooth passing; not a chain mode, not computed here)\n"
        ));
        r.push_str(&format!(
            "\n  Table 7.2 is multiples of {:.4} Hz (least squares); the model's fundamental is {:.4} Hz and the string's {:.4} Hz:\n",
            tc.thesis_fundamental_hz, tc.model_fundamental_hz, tc.string_fundamental_hz
        ));
        r.push_str(&format!(
            "  the thesis' numbers are {:.4} times the model's ({:+.1} %{}). They would follow from\n  k = {:.3e} N/m, or an element mass of {:.1} kg, or (at the same wave speed) a loop of {:.1} m.\n",
            tc.ratio,
            (tc.ratio - 1.0) * 100.0,
            if (tc.ratio * 2f64.sqrt() - 1.0).abs() < 0.01 {
                format!("; {:.2} % from 1/sqrt(2) = 0.7071: k/2 or 2m", (tc.ratio * 2f64.sqrt() - 1.0).abs() * 100.0)
            } else {
                String::new()
            },
            tc.stiffness_for_thesis,
            tc.mass_for_thesis,
            tc.loop_length_for_thesis
        ));
        r
    }

    pub fn csv(&self) -> String {
        let mut s = String::from("mode,lambda [1/s^2],f model [Hz],f ring formula [Hz],relative error\n");
        for i in 0..self.n {
            s.push_str(&format!(
                "{},{:e},{:e},{:e},{}\n",
                i,
                self.eigenvalues[i],
                self.frequencies_hz[i],
                self.analytic_hz[i],
                self.relative_error(i).map(|e| format!("{e:e}")).unwrap_or_default()
            ));
        }
        s
    }

    pub fn summary(&self, count: usize) -> serde_json::Value {
        let tc = self.thesis_comparison();
        let h = self.harmonics(10);
        serde_json::json!({
            "system": self.system,
            "n": self.n,
            "m_kg": self.m,
            "k_N_per_m": self.k,
            "uniform_masses": self.uniform,
            "operating_point": "initial state: pretensioned, at rest",
            "links_in_tension": self.links_in_tension,
            "links": self.n_links,
            "min_extension_m": self.min_extension,
            "symmetry_residual": self.symmetry_residual,
            "zero_mode_ratio": self.zero_mode_ratio,
            "positive_eigenvalue_ratio": self.positive_ratio,
            "eigen_solve_s": self.solve_seconds,
            "lowest_modes": (0..count.min(self.n)).map(|i| serde_json::json!({
                "mode": i, "f_model_Hz": self.frequencies_hz[i], "f_ring_formula_Hz": self.analytic_hz[i],
                "relative_error": self.relative_error(i)
            })).collect::<Vec<_>>(),
            "max_relative_error_lowest": self.max_relative_error(count),
            "max_relative_error_all": self.max_relative_error(self.n),
            "continuous_string": {
                "loop_length_m": self.loop_length,
                "element_length_m": self.element_length,
                "mass_per_length_kg_per_m": self.m / self.element_length,
                "wave_speed_m_per_s": self.wave_speed,
                "f_j_Hz": (1..=10).map(|j| self.string_frequency(j)).collect::<Vec<_>>()
            },
            "harmonics_model_Hz": h,
            "thesis_table_7_2": {
                "natural_frequencies_Hz": THESIS_TABLE_7_2_HZ,
                "polygon_frequency_Hz": THESIS_POLYGON_HZ,
                "fundamental_least_squares_Hz": tc.thesis_fundamental_hz,
                "ratio_thesis_to_model": tc.ratio,
                "stiffness_that_gives_it_N_per_m": tc.stiffness_for_thesis,
                "element_mass_that_gives_it_kg": tc.mass_for_thesis,
                "loop_length_that_gives_it_at_same_wave_speed_m": tc.loop_length_for_thesis
            }
        })
    }
}

/// Runs `afc modes` and writes `results/modes/` (or `out`): `frequencies.csv`, `summary.json`,
/// `plots/harmonics.svg` and `plots/spectrum.svg`.
pub fn run(opts: &ModesOptions, count: usize, out: Option<&Path>) -> Result<String, AnalysisError> {
    if count == 0 {
        return Err(AnalysisError::Invalid("--count must be at least 1".to_string()));
    }
    let modes = analyse(opts)?;
    let dest: PathBuf = out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("results/modes"));
    let summary = serde_json::to_string_pretty(&modes.summary(count))?;
    let csv = modes.csv();
    let h = modes.harmonics(count.max(10));
    let harm = crate::output::plot::Panel {
        title: "Chain natural frequencies by harmonic j".into(),
        y_label: "f [Hz]".into(),
        lines: vec![
            crate::output::plot::Line {
                label: "model (eigen-analysis)".into(),
                points: h.iter().enumerate().map(|(j, f)| ((j + 1) as f64, *f)).collect(),
            },
            crate::output::plot::Line {
                label: "continuous string j c/L".into(),
                points: (1..=h.len()).map(|j| (j as f64, modes.string_frequency(j))).collect(),
            },
            crate::output::plot::Line {
                label: "thesis Table 7.2".into(),
                points: THESIS_TABLE_7_2_HZ.iter().enumerate().map(|(j, f)| ((j + 1) as f64, *f)).collect(),
            },
        ],
        ..Default::default()
    };
    let spectrum = crate::output::plot::Panel {
        title: "All natural frequencies: model and discrete ring formula".into(),
        y_label: "f [Hz]".into(),
        lines: vec![
            crate::output::plot::Line {
                label: "model".into(),
                points: modes.frequencies_hz.iter().enumerate().map(|(i, f)| (i as f64, *f)).collect(),
            },
            crate::output::plot::Line {
                label: "ring formula".into(),
                points: modes.analytic_hz.iter().enumerate().map(|(i, f)| (i as f64, *f)).collect(),
            },
        ],
        ..Default::default()
    };
    let harm_plot = crate::output::plot::render(&crate::output::plot::XyPanel {
        panel: &harm,
        size: (900, 500),
        x_label: "harmonic j",
    })?;
    let spec_plot = crate::output::plot::render(&crate::output::plot::XyPanel {
        panel: &spectrum,
        size: (900, 500),
        x_label: "mode number",
    })?;
    write_atomically(&dest, |dir| {
        crate::output::write_file(dir, "frequencies.csv", &csv)?;
        crate::output::write_file(dir, "summary.json", &summary)?;
        harm_plot.write(dir, "plots/harmonics")?;
        spec_plot.write(dir, "plots/spectrum")
    })?;
    let mut report = modes.report(count);
    report.push_str(&format!("\nwrote {}\n", dest.display()));
    Ok(report)
}
