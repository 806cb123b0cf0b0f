//! `afc motor-fit`: the equivalent-circuit values of an induction motor fitted to its datasheet.
//!
//! The unknowns are the five ohm values of the single-cage circuit of [`super::circuit`] (`R_s`,
//! `X_ls`, `R_r`, `X_lr`, `X_m`), fitted as logarithms so that they stay positive. The residuals are
//! the relative errors of the circuit against seven datasheet numbers: the rated current, power
//! factor, efficiency and torque (the rated power over the rated speed), the locked-rotor torque and
//! current, and the breakdown torque. The least squares are solved by the `levenberg-marquardt`
//! crate (MINPACK's algorithm) from a few starting points; the best is kept.
//!
//! The circuit has no iron, friction or stray loss (nor has the dynamic model, docs/physics.md §2),
//! so its efficiency is `T_e w_m / P_in` and every loss of the datasheet except the rotor copper loss
//! ends up in `R_s`: docs/analyses.md records that decision.
//!
//! When the best fit misses a point by more than [`TOLERANCE`], each point is left out in turn and
//! the others are fitted again; the points whose omission lets the rest be met are the ones the
//! single cage cannot meet together with the others, and the report says so with the value the
//! circuit then gives them.

use std::path::{Path, PathBuf};

use levenberg_marquardt::{differentiate_numerically, LeastSquaresProblem, LevenbergMarquardt};
use nalgebra_lm::{storage::Owned, DVector, Dyn, OMatrix, Vector5, U5};
use serde::Deserialize;

use super::circuit::Circuit;
use super::AnalysisError;

/// The largest relative error a fitted point may have.
pub const TOLERANCE: f64 = 0.02;

/// The model a fitted motor extends, and the path of its circuit parameters in it.
pub const BASE_MODEL: &str = "induction_motor";
const BASE_PREFIX: &str = "em.";

/// A motor datasheet, as `afc motor-fit` reads it (docs/analyses.md gives the format).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Datasheet {
    #[serde(default)]
    pub title: String,
    pub motor: Motor,
    pub rated: Rated,
    pub locked_rotor: LockedRotor,
    pub breakdown: Breakdown,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Rated output power, kW.
    #[serde(rename = "power_kW")]
    pub power_kw: f64,
    /// Rated line voltage, V RMS.
    #[serde(rename = "voltage_V")]
    pub voltage: f64,
    #[serde(rename = "frequency_Hz")]
    pub frequency: f64,
    pub poles: u32,
    /// Rotor inertia, kg m^2, if the datasheet gives it.
    #[serde(rename = "inertia_kg_m2")]
    pub inertia: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rated {
    pub speed_rpm: f64,
    #[serde(rename = "current_A")]
    pub current: f64,
    /// A fraction: 97.2 % is 0.972.
    pub efficiency: f64,
    pub power_factor: f64,
    /// The datasheet's full-load torque, checked against power over speed (the fit uses the latter).
    #[serde(rename = "torque_N_m")]
    pub torque: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockedRotor {
    #[serde(rename = "torque_N_m")]
    pub torque: f64,
    #[serde(rename = "current_A")]
    pub current: f64,
    /// Reported beside the fit, not fitted.
    pub power_factor: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Breakdown {
    #[serde(rename = "torque_N_m")]
    pub torque: f64,
    /// Reported beside the fit, not fitted.
    pub speed_rpm: Option<f64>,
}

impl Datasheet {
    fn w_sync(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.motor.frequency * 2.0 / self.motor.poles as f64
    }

    fn n_sync_rpm(&self) -> f64 {
        120.0 * self.motor.frequency / self.motor.poles as f64
    }

    /// Rated slip.
    pub fn rated_slip(&self) -> f64 {
        1.0 - self.rated.speed_rpm / self.n_sync_rpm()
    }

    /// Rated shaft torque from the rated power and speed, N m.
    pub fn rated_torque(&self) -> f64 {
        self.motor.power_kw * 1e3 / (self.rated.speed_rpm * std::f64::consts::PI / 30.0)
    }

    /// The circuit with these ohm values at the datasheet's voltage, frequency and poles.
    pub fn circuit(&self, ohms: [f64; 5]) -> Circuit {
        let [r_s, x_ls, r_r, x_lr, x_m] = ohms;
        Circuit {
            r_s,
            x_ls,
            r_r,
            x_lr,
            x_m,
            v_rated: self.motor.voltage,
            f_rated: self.motor.frequency,
            poles: self.motor.poles as f64,
        }
    }
}

fn invalid(key: &str, v: f64, why: &str) -> AnalysisError {
    AnalysisError::Invalid(format!("{key} = {v}: {why}"))
}

fn positive(key: &str, v: f64) -> Result<(), AnalysisError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "must be a positive finite number"))
    }
}

fn fraction(key: &str, v: f64, example: &str) -> Result<(), AnalysisError> {
    if v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(invalid(key, v, &format!("must be a fraction in (0, 1] ({example})")))
    }
}

/// Parses and checks a datasheet's text; `origin` names it in messages.
pub fn parse(text: &str, origin: &str) -> Result<Datasheet, AnalysisError> {
    let d: Datasheet = toml::from_str(text)
        .map_err(|e| AnalysisError::Toml { origin: origin.to_string(), message: e.to_string() })?;
    check(&d).map_err(|e| AnalysisError::At { at: origin.to_string(), source: Box::new(e) })?;
    Ok(d)
}

/// Checks each value, and the rated point against itself, since no circuit can meet a datasheet
/// that contradicts itself.
fn check(d: &Datasheet) -> Result<(), AnalysisError> {
    positive("motor.power_kW", d.motor.power_kw)?;
    positive("motor.voltage_V", d.motor.voltage)?;
    positive("motor.frequency_Hz", d.motor.frequency)?;
    if d.motor.poles < 2 || !d.motor.poles.is_multiple_of(2) {
        return Err(invalid("motor.poles", d.motor.poles as f64, "must be an even number, 2 or more"));
    }
    if let Some(j) = d.motor.inertia {
        positive("motor.inertia_kg_m2", j)?;
    }
    let n_sync = d.n_sync_rpm();
    let r = &d.rated;
    if !(r.speed_rpm > 0.0 && r.speed_rpm < n_sync) {
        return Err(invalid(
            "rated.speed_rpm",
            r.speed_rpm,
            &format!(
                "must be between 0 and the synchronous speed {n_sync} rpm of {} poles at {} Hz",
                d.motor.poles, d.motor.frequency
            ),
        ));
    }
    positive("rated.current_A", r.current)?;
    if !(r.efficiency > 0.0 && r.efficiency < 1.0) {
        return Err(invalid(
            "rated.efficiency",
            r.efficiency,
            "must be a fraction in (0, 1) (97.2 % is 0.972)",
        ));
    }
    fraction("rated.power_factor", r.power_factor, "0.887, not 88.7")?;
    let p_in_eta = d.motor.power_kw / r.efficiency;
    let p_in_vi = 3f64.sqrt() * d.motor.voltage * r.current * r.power_factor / 1e3;
    if ((p_in_eta - p_in_vi) / p_in_eta).abs() > TOLERANCE {
        return Err(AnalysisError::Invalid(format!(
            "rated: the input power is motor.power_kW/rated.efficiency = {p_in_eta:.1} kW but \
             sqrt(3)*motor.voltage_V*rated.current_A*rated.power_factor = {p_in_vi:.1} kW; the rated \
             point contradicts itself by more than {:.0} %, so no circuit can meet it",
            TOLERANCE * 100.0
        )));
    }
    if let Some(t) = r.torque {
        let t_p = d.rated_torque();
        if ((t - t_p) / t_p).abs() > 0.01 {
            return Err(invalid(
                "rated.torque_N_m",
                t,
                &format!(
                    "differs by more than 1 % from motor.power_kW over rated.speed_rpm, {t_p:.1} N m \
                     (the torque must be the shaft torque at the rated point)"
                ),
            ));
        }
    }
    let l = &d.locked_rotor;
    positive("locked_rotor.torque_N_m", l.torque)?;
    positive("locked_rotor.current_A", l.current)?;
    if l.current <= r.current {
        return Err(invalid(
            "locked_rotor.current_A",
            l.current,
            &format!("must be larger than rated.current_A = {}", r.current),
        ));
    }
    if let Some(pf) = l.power_factor {
        fraction("locked_rotor.power_factor", pf, "0.169, not 16.9")?;
    }
    let b = &d.breakdown;
    positive("breakdown.torque_N_m", b.torque)?;
    if b.torque <= d.rated_torque() {
        return Err(invalid(
            "breakdown.torque_N_m",
            b.torque,
            &format!("must be larger than the rated torque {:.1} N m", d.rated_torque()),
        ));
    }
    if let Some(n) = b.speed_rpm {
        if !(n > 0.0 && n < r.speed_rpm) {
            return Err(invalid(
                "breakdown.speed_rpm",
                n,
                &format!("must be between 0 and rated.speed_rpm = {}", r.speed_rpm),
            ));
        }
    }
    Ok(())
}

/// Reads and checks a datasheet file.
pub fn load(path: &Path) -> Result<Datasheet, AnalysisError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| AnalysisError::Read { path: path.to_path_buf(), source })?;
    parse(&text, &path.display().to_string())
}

/// The fitted points, in the order of the residual vector.
pub const POINTS: [&str; 7] = [
    "rated current [A]",
    "rated power factor",
    "rated efficiency",
    "rated torque [N m]",
    "locked-rotor torque [N m]",
    "locked-rotor current [A]",
    "breakdown torque [N m]",
];

/// The first four of [`POINTS`] are the rated point.
const RATED_POINTS: usize = 4;
/// The index of the breakdown torque in [`POINTS`].
const BREAKDOWN: usize = 6;

/// What the circuit gives for each point of [`POINTS`], then the two reported ones (locked-rotor
/// power factor and breakdown speed in rpm).
fn model_values(d: &Datasheet, c: &Circuit) -> ([f64; 7], [f64; 2]) {
    let s = d.rated_slip();
    let rated = c.operating(s);
    let w_m = (1.0 - s) * d.w_sync();
    let locked = c.operating(1.0);
    let (t_max, s_max) = c.breakdown();
    (
        [
            rated.current,
            rated.power_factor,
            rated.torque * w_m / rated.input_power,
            rated.torque,
            locked.torque,
            locked.current,
            t_max,
        ],
        [locked.power_factor, (1.0 - s_max) * d.n_sync_rpm()],
    )
}

fn datasheet_values(d: &Datasheet) -> [f64; 7] {
    [
        d.rated.current,
        d.rated.power_factor,
        d.rated.efficiency,
        d.rated_torque(),
        d.locked_rotor.torque,
        d.locked_rotor.current,
        d.breakdown.torque,
    ]
}

/// The least-squares problem: log ohm values, relative errors of the points in `used`.
#[derive(Clone)]
struct Problem<'a> {
    d: &'a Datasheet,
    target: [f64; 7],
    used: Vec<usize>,
    p: Vector5<f64>,
}

impl Problem<'_> {
    fn ohms(&self) -> [f64; 5] {
        [0, 1, 2, 3, 4].map(|k| self.p[k].exp())
    }
}

impl LeastSquaresProblem<f64, Dyn, U5> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U5>;
    type ParameterStorage = Owned<f64, U5>;

    fn set_params(&mut self, p: &Vector5<f64>) {
        self.p.copy_from(p);
    }

    fn params(&self) -> Vector5<f64> {
        self.p
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let (m, _) = model_values(self.d, &self.d.circuit(self.ohms()));
        let r =
            DVector::from_iterator(self.used.len(), self.used.iter().map(|&k| m[k] / self.target[k] - 1.0));
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U5>> {
        differentiate_numerically(&mut self.clone())
    }
}

/// Starting points: the usual estimates from the datasheet (locked-rotor reactance split between
/// the leakages, the magnetising reactance from the rated reactive current, the rotor resistance
/// from the rated slip) with a few splits of the leakage, since the least squares have local minima.
fn starts(d: &Datasheet) -> Vec<[f64; 5]> {
    let v = d.motor.voltage / 3f64.sqrt();
    let z_b = d.motor.voltage.powi(2) / (d.motor.power_kw * 1e3);
    let x_lr_total = 0.9 * v / d.locked_rotor.current;
    let sin_phi = (1.0 - d.rated.power_factor.powi(2)).sqrt();
    let x_m = v / (d.rated.current * sin_phi);
    let r_r = d.rated_slip() * v / (d.rated.current * d.rated.power_factor);
    let mut out = Vec::new();
    for share in [0.5, 0.3, 0.7] {
        for r_s in [0.005 * z_b, 0.02 * z_b] {
            out.push([r_s, share * x_lr_total, r_r, (1.0 - share) * x_lr_total, x_m]);
        }
    }
    out
}

/// The best least-squares fit of the points in `used`: ohm values and the sum of squared residuals.
fn fit_points(d: &Datasheet, used: &[usize], extra_start: Option<[f64; 5]>) -> Option<([f64; 5], f64)> {
    let target = datasheet_values(d);
    let mut best: Option<([f64; 5], f64)> = None;
    for start in extra_start.into_iter().chain(starts(d)) {
        let p = Vector5::from_iterator(start.iter().map(|v| v.ln()));
        let problem = Problem { d, target, used: used.to_vec(), p };
        let (solved, _report) =
            LevenbergMarquardt::new().with_patience(400).with_tol(1e-14).minimize(problem);
        let Some(r) = solved.residuals() else { continue };
        let cost = r.norm_squared();
        if best.is_none_or(|(_, c)| cost < c) {
            best = Some((solved.ohms(), cost));
        }
    }
    best
}

/// What a row of the residual table is to the written fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// One of the [`POINTS`] the written fit was fitted to.
    Fitted,
    /// One of the [`POINTS`] the written fit leaves out, since it cannot be met with the others.
    LeftOut,
    /// A datasheet value shown beside the fit and never fitted.
    Reported,
}

/// One row of the residual table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub point: &'static str,
    pub datasheet: f64,
    pub model: f64,
    pub role: Role,
}

impl Row {
    /// Relative error of the model, (model - datasheet)/datasheet.
    pub fn error(&self) -> f64 {
        self.model / self.datasheet - 1.0
    }
}

/// Points (indices into [`POINTS`]) that the single cage cannot meet together with the others:
/// without them, the others are met within [`TOLERANCE`].
#[derive(Clone, Debug, PartialEq)]
pub struct Omission {
    pub points: Vec<usize>,
    /// The fit of the other points: `R_s`, `X_ls`, `R_r`, `X_lr`, `X_m` in ohms.
    pub ohms: [f64; 5],
    /// The largest relative error of the other points.
    pub others_worst: f64,
    /// The sum of squared relative errors over all points.
    pub cost_all: f64,
}

/// The result of a fit.
#[derive(Clone, Debug)]
pub struct MotorFit {
    pub datasheet: Datasheet,
    /// The written fit: `R_s`, `X_ls`, `R_r`, `X_lr`, `X_m` in ohms.
    pub ohms: [f64; 5],
    pub rows: Vec<Row>,
    /// The least squares over all points and its largest relative error.
    pub all_points: ([f64; 5], f64),
    /// Empty when all points are met together; otherwise every smallest set of points whose
    /// omission lets the others be met. The written fit is the one of these with the smallest error
    /// over all points.
    pub omissions: Vec<Omission>,
}

impl MotorFit {
    /// The largest relative error of the points the written fit was fitted to.
    pub fn worst(&self) -> f64 {
        self.rows.iter().filter(|r| r.role == Role::Fitted).map(|r| r.error().abs()).fold(0.0, f64::max)
    }

    pub fn circuit(&self) -> Circuit {
        self.datasheet.circuit(self.ohms)
    }

    /// The points the written fit leaves out.
    pub fn left_out(&self) -> Vec<&'static str> {
        self.rows.iter().filter(|r| r.role == Role::LeftOut).map(|r| r.point).collect()
    }
}

fn rows(d: &Datasheet, ohms: [f64; 5], left_out: &[usize]) -> Vec<Row> {
    let (m, reported) = model_values(d, &d.circuit(ohms));
    let target = datasheet_values(d);
    let mut rows: Vec<Row> = (0..POINTS.len())
        .map(|k| Row {
            point: POINTS[k],
            datasheet: target[k],
            model: m[k],
            role: if left_out.contains(&k) { Role::LeftOut } else { Role::Fitted },
        })
        .collect();
    if let Some(pf) = d.locked_rotor.power_factor {
        rows.push(Row {
            point: "locked-rotor power factor",
            datasheet: pf,
            model: reported[0],
            role: Role::Reported,
        });
    }
    if let Some(n) = d.breakdown.speed_rpm {
        rows.push(Row {
            point: "breakdown speed [rpm]",
            datasheet: n,
            model: reported[1],
            role: Role::Reported,
        });
    }
    rows
}

/// The relative errors of all points for these ohm values.
fn errors(d: &Datasheet, ohms: [f64; 5]) -> [f64; 7] {
    let (m, _) = model_values(d, &d.circuit(ohms));
    let target = datasheet_values(d);
    [0, 1, 2, 3, 4, 5, 6].map(|k| m[k] / target[k] - 1.0)
}

/// All sets of `size` indices out of `n`, in lexicographic order.
fn combinations(n: usize, size: usize) -> Vec<Vec<usize>> {
    if size == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for first in 0..n {
        for rest in combinations(n, size - 1) {
            if rest.first().is_none_or(|&r| r > first) {
                let mut c = vec![first];
                c.extend(rest);
                out.push(c);
            }
        }
    }
    out
}

/// The most points a fit may leave out: with three left out, four points remain for five unknowns.
const MAX_LEFT_OUT: usize = 3;

/// Fits the single-cage circuit to the datasheet; see the module documentation.
pub fn fit(d: &Datasheet) -> Result<MotorFit, AnalysisError> {
    let n = POINTS.len();
    let all: Vec<usize> = (0..n).collect();
    let (ohms_all, _) = fit_points(d, &all, None).ok_or_else(|| {
        AnalysisError::Invalid("the least squares found no finite circuit for this datasheet".to_string())
    })?;
    let worst_all = errors(d, ohms_all).iter().map(|e| e.abs()).fold(0.0, f64::max);
    let mut omissions = Vec::new();
    if worst_all > TOLERANCE {
        for size in 1..=MAX_LEFT_OUT {
            for left_out in combinations(n, size) {
                let others: Vec<usize> = all.iter().copied().filter(|j| !left_out.contains(j)).collect();
                let Some((o, _)) = fit_points(d, &others, Some(ohms_all)) else { continue };
                let e = errors(d, o);
                let others_worst = others.iter().map(|&j| e[j].abs()).fold(0.0, f64::max);
                if others_worst <= TOLERANCE {
                    let cost_all = e.iter().map(|v| v * v).sum();
                    omissions.push(Omission { points: left_out, ohms: o, others_worst, cost_all });
                }
            }
            if !omissions.is_empty() {
                break;
            }
        }
    }
    // A conveyor runs between the rated point and breakdown, so the written fit keeps as much of
    // the rated point as it can, then the breakdown torque, then misses the others least.
    let priority = |o: &Omission| {
        (o.points.iter().filter(|&&k| k < RATED_POINTS).count(), o.points.contains(&BREAKDOWN))
    };
    let chosen =
        omissions.iter().min_by(|a, b| priority(a).cmp(&priority(b)).then(a.cost_all.total_cmp(&b.cost_all)));
    let (ohms, left_out) = match chosen {
        Some(o) => (o.ohms, o.points.clone()),
        None => (ohms_all, Vec::new()),
    };
    Ok(MotorFit {
        datasheet: d.clone(),
        ohms,
        rows: rows(d, ohms, &left_out),
        all_points: (ohms_all, worst_all),
        omissions,
    })
}

/// `v` with `digits` significant digits, as a literal of the model language.
fn literal(v: f64, digits: i32) -> String {
    let mag = v.abs().log10().floor() as i32;
    let decimals = (digits - 1 - mag).max(0) as usize;
    format!("{v:.decimals$}")
}

impl MotorFit {
    /// The residual table, one line per point, each line prefixed by `prefix`.
    pub fn table(&self, prefix: &str) -> String {
        let mut s = format!("{prefix}{:<28}{:>12}{:>12}{:>10}\n", "point", "datasheet", "fit", "error");
        for r in &self.rows {
            let note = match r.role {
                Role::Fitted => "",
                Role::LeftOut => "  (left out: cannot be met with the others)",
                Role::Reported => "  (reported, not fitted)",
            };
            s.push_str(&format!(
                "{prefix}{:<28}{:>12}{:>12}{:>9.2} %{note}\n",
                r.point,
                literal(r.datasheet, 5),
                literal(r.model, 5),
                100.0 * r.error()
            ));
        }
        s
    }

    /// The verdict: every point met, or which cannot be met together and why.
    pub fn verdict(&self, prefix: &str) -> String {
        let tol = TOLERANCE * 100.0;
        if self.omissions.is_empty() && self.all_points.1 <= TOLERANCE {
            return format!(
                "{prefix}Every fitted point is met within {tol:.0} % (largest error {:.2} %).\n",
                100.0 * self.worst()
            );
        }
        let mut s = format!(
            "{prefix}A single-cage circuit cannot meet every point within {tol:.0} %: the least squares over all\n\
             {prefix}points miss one by {:.1} %.\n",
            100.0 * self.all_points.1
        );
        if self.omissions.is_empty() {
            s.push_str(&format!(
                "{prefix}Leaving out up to {MAX_LEFT_OUT} points does not let the others be met either; the table is\n\
                 {prefix}the least squares over all points.\n"
            ));
            return s;
        }
        let names =
            |o: &Omission| o.points.iter().map(|&k| short(POINTS[k])).collect::<Vec<_>>().join(" and ");
        for o in &self.omissions {
            let e = errors(&self.datasheet, o.ohms);
            let (m, _) = model_values(&self.datasheet, &self.datasheet.circuit(o.ohms));
            let gives: Vec<String> =
                o.points.iter().map(|&k| format!("{} {:+.1} %", literal(m[k], 4), 100.0 * e[k])).collect();
            s.push_str(&format!(
                "{prefix}Without the {} the others are met within {:.2} %,\n{prefix}  and the circuit gives {}.\n",
                names(o),
                100.0 * o.others_worst,
                gives.join(" and ")
            ));
        }
        s.push_str(&format!(
            "{prefix}The table is the fit without the {}: of these fits, the one that keeps the most\n\
             {prefix}of the rated point, then the breakdown torque, then has the smallest error over all points.\n",
            self.left_out().iter().map(|p| short(p)).collect::<Vec<_>>().join(" and ")
        ));
        let locked = |k: &&'static str| k.starts_with("locked-rotor");
        if self.left_out().iter().all(locked) {
            let d = &self.datasheet;
            s.push_str(&format!(
                "{prefix}Why: one cage has the same rotor resistance and leakage at standstill as at rated slip.\n\
                 {prefix}The resistance that gives the rated slip ({:.2} %) with a breakdown torque of {:.2} times\n\
                 {prefix}rated, and the leakage that limits that breakdown torque, give the locked-rotor values\n\
                 {prefix}above; the datasheet's ({:.2} times rated torque, {:.2} times rated current) need a\n\
                 {prefix}rotor whose resistance rises and leakage falls with the slip frequency (deep bars or a\n\
                 {prefix}double cage), which `{BASE_MODEL}` does not have.\n",
                100.0 * d.rated_slip(),
                d.breakdown.torque / d.rated_torque(),
                d.locked_rotor.torque / d.rated_torque(),
                d.locked_rotor.current / d.rated.current
            ));
        }
        s
    }

    /// The model file: a variant of [`BASE_MODEL`] with the fitted values, the residual table and the
    /// verdict as comments.
    pub fn model_file(&self, name: &str, source: &str) -> String {
        let d = &self.datasheet;
        let title = if d.title.is_empty() { source.to_string() } else { d.title.clone() };
        let mut s = format!(
            "// {name}: `{BASE_MODEL}` with its equivalent circuit fitted to a datasheet by\n\
             // `afc motor-fit {source}` (docs/analyses.md): {title}.\n\
             // Single cage, least squares on the relative errors of the fitted points. The circuit has no\n\
             // iron or friction loss, so every loss but the rotor copper loss is in R_s.\n//\n"
        );
        s.push_str(&self.table("//   "));
        s.push_str("//\n");
        s.push_str(&self.verdict("// "));
        if d.motor.voltage != 3300.0 || d.motor.frequency != 50.0 {
            s.push_str(&format!(
                "//\n// The supply inputs keep the base's defaults (V = 3300 V, f = 50 Hz): run it with\n\
                 // --input V={} --input f={}.\n",
                d.motor.voltage, d.motor.frequency
            ));
        }
        let [r_s, x_ls, r_r, x_lr, x_m] = self.ohms;
        let p = BASE_PREFIX;
        let mut mods = vec![
            format!("{p}S_rated = {}", literal(d.motor.power_kw * 1e3, 6)),
            format!("{p}V_rated = {}", literal(d.motor.voltage, 6)),
            format!("{p}f_rated = {}", literal(d.motor.frequency, 6)),
            format!("{p}P = {}", d.motor.poles),
            // The full-load point, from which a drive computes its gearbox or CST loss.
            format!("{p}T_FL = {}", literal(d.rated_torque(), 6)),
            format!("{p}w_FL = {}", literal(d.rated.speed_rpm * std::f64::consts::PI / 30.0, 6)),
        ];
        if let Some(j) = d.motor.inertia {
            mods.push(format!("J = {}", literal(j, 6)));
        }
        let ohm_mods = [("R_s", r_s), ("X_ls", x_ls), ("R_r", r_r), ("X_lr", x_lr), ("X_m", x_m)]
            .map(|(n, v)| format!("{p}{n} = {}", literal(v, 6)));
        s.push_str(&format!(
            "model {name} \"Induction motor fitted to its datasheet by afc motor-fit\"\n    extends {BASE_MODEL}(\n        {},\n        {}) {{\n}}\n",
            mods.join(", "),
            ohm_mods.join(", ")
        ));
        s
    }
}

/// A point's name without its unit, for sentences.
fn short(point: &str) -> &str {
    point.split(" [").next().unwrap_or(point)
}

/// Whether `name` can name a model: a letter or `_`, then letters, digits and `_`.
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Runs `afc motor-fit`: fits, writes the model file (default `results/motor_fit/NAME.model`, NAME
/// by default the datasheet's file stem) and returns the report.
pub fn run(file: &Path, name: Option<&str>, out: Option<&Path>) -> Result<String, AnalysisError> {
    let d = load(file)?;
    let stem = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    // A model's name is its file's name, so that components and `extends` can find it.
    let name = name.map(str::to_string).or_else(|| out.map(stem)).unwrap_or_else(|| stem(file));
    if let Some(o) = out {
        if o.extension().is_none_or(|e| e != "model") || stem(o) != name {
            return Err(AnalysisError::Invalid(format!(
                "--out {}: the model file must be `{name}.model` in some folder, since a model's name is \
                 its file's name",
                o.display()
            )));
        }
    }
    if !is_identifier(&name) || name == BASE_MODEL {
        return Err(AnalysisError::Invalid(format!(
            "`{name}` cannot name the fitted model: give --name a name of letters, digits and `_`, \
             starting with a letter, other than `{BASE_MODEL}`"
        )));
    }
    let f = fit(&d)?;
    let dest: PathBuf = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("results/motor_fit").join(format!("{name}.model")));
    if let Some(dir) = dest.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|source| AnalysisError::WriteNamed { name: dir.display().to_string(), source })?;
    }
    let text = f.model_file(&name, &file.display().to_string());
    std::fs::write(&dest, text)
        .map_err(|source| AnalysisError::WriteNamed { name: dest.display().to_string(), source })?;
    let [r_s, x_ls, r_r, x_lr, x_m] = f.ohms;
    let mut report = format!("wrote {}\n", dest.display());
    report.push_str(&format!(
        "  R_s {} ohm, X_ls {} ohm, R_r {} ohm, X_lr {} ohm, X_m {} ohm\n",
        literal(r_s, 4),
        literal(x_ls, 4),
        literal(r_r, 4),
        literal(x_lr, 4),
        literal(x_m, 4)
    ));
    report.push_str(&f.table("  "));
    report.push_str(&f.verdict("  "));
    Ok(report)
}
