//! `afc identify`: the friction coefficients of docs/physics.md §8 from the AFC tests of thesis Appendix B.
//!
//! Method (Appendix B.2, reconstructed as a power balance; the equations are garbled in the text
//! but their structure and the tables survive). For every recorded test state the power the motors
//! draw, times the drive efficiency `eta = eta_motor * eta_gearbox * eta_coupling * eta_sprocket`
//! (eq. B.1 has the last three), is the power delivered to the chain at the chain speed `v`:
//!
//! ```text
//! eta * P / v = mu_chain * m_chain g cos(a)                     chain assembly on the pans (B.4)
//!             + mu_coal  * m_top   g cos(a) - m_top g sin(a)     coal on the top race, downhill (B.24)
//!             + mu_cb    * m_bot   g cos(a) + m_bot g sin(a)     carry-back on the bottom race, uphill (B.9)
//! ```
//!
//! with `a = atan(gradient)` (favourable: the TG end higher), `m_chain = chain density * chain
//! length` (B.5; the chain's gravity cancels between the races), `m_top = m_l * top loaded length`
//! (B.23) and `m_bot = carry_back * m_l * bottom loaded length` (B.11, B.12), where the loaded mass per
//! metre is `m_l = eta_l rho H w v_sh / (v - v_sh)` (B.13, B.14: the shearer's extraction rate over the
//! speed of the chain relative to the shearer, which cuts towards the MG, the direction of the top
//! race).
//!
//! The equations are linear in the three coefficients. The data file lists the records and the
//! equations to solve: a record, or the difference of two records (the thesis subtracts the no-load
//! power from the coal-load power, and the "+1 cycle" power from the "last lump" power). Three
//! independent equations are solved exactly; more are solved in the least-squares sense (SVD).
//! As a check the command also fits all records directly in the least-squares sense.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;

use super::AnalysisError;
use crate::output::write_atomically;

/// The names of the three coefficients, in the order of the unknown vector.
pub const COEFFICIENTS: [&str; 3] = ["mu_chain", "mu_coal", "mu_carry_back"];

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataFile {
    #[serde(default)]
    pub title: String,
    pub drive: Drive,
    pub conveyor: Conveyor,
    pub material: Material,
    #[serde(rename = "record")]
    pub records: Vec<Record>,
    #[serde(rename = "equation", default)]
    pub equations: Vec<Equation>,
    pub thesis: Option<Thesis>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drive {
    pub eta_gearbox: f64,
    pub eta_coupling: f64,
    pub eta_sprocket: f64,
    #[serde(default = "one")]
    pub eta_motor: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conveyor {
    pub face_length_m: f64,
    pub chain_length_m: f64,
    pub chain_density_kg_per_m: f64,
    pub chain_speed_m_per_s: f64,
    /// Rise over run, positive when the TG end is higher (favourable: coal runs downhill to the MG).
    pub gradient: f64,
    pub carry_back: f64,
    pub g: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    pub density_kg_per_m3: f64,
    pub loading_efficiency: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cut {
    pub web_m: f64,
    pub height_m: f64,
    pub shearer_speed_m_per_min: f64,
    /// True when the shearer cuts towards the MG (with the top race chain): relative speed `v - v_sh`.
    #[serde(default = "yes")]
    pub toward_mg: bool,
}

fn yes() -> bool {
    true
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    pub name: String,
    #[serde(default)]
    pub source: String,
    pub power_mg_kw: f64,
    pub power_tg_kw: f64,
    /// The table's total, checked against the sum.
    pub power_total_kw: Option<f64>,
    /// Length of the top race carrying coal, m.
    #[serde(default)]
    pub top_loaded_length_m: f64,
    /// Length of the bottom race carrying carry-back, m.
    #[serde(default)]
    pub bottom_loaded_length_m: f64,
    /// The cut that loaded the coal (needed when a loaded length is nonzero).
    pub cut: Option<Cut>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Equation {
    pub name: String,
    pub plus: String,
    pub minus: Option<String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thesis {
    #[serde(default)]
    pub source: String,
    pub mu_chain: f64,
    pub mu_coal: f64,
    pub mu_carry_back: f64,
}

/// The masses and forces of one record.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordTerms {
    pub name: String,
    pub power_kw: f64,
    /// Power delivered to the chain, `eta * P`, W.
    pub chain_power_w: f64,
    /// Force on the chain, `eta P / v`, N.
    pub force_n: f64,
    /// Loading rate, kg/s, and loaded mass per metre of the top race, kg/m (0 without a cut).
    pub loading_rate_kg_per_s: f64,
    pub loaded_kg_per_m: f64,
    pub m_top_kg: f64,
    pub m_bottom_kg: f64,
    /// Coefficients of the unknowns (N per unit mu) and the gravity force (N).
    pub row: [f64; 3],
    pub gravity_n: f64,
}

/// One solved equation set.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    pub label: String,
    pub equations: Vec<String>,
    pub mu: [f64; 3],
    /// Residual per equation, as motor power in kW.
    pub residual_kw: Vec<f64>,
    /// Singular values of the (column-scaled) system, for conditioning.
    pub rank: usize,
}

/// The result of `afc identify`.
#[derive(Clone, Debug)]
pub struct Identification {
    pub title: String,
    pub eta: f64,
    pub alpha_rad: f64,
    pub m_chain_kg: f64,
    pub records: Vec<RecordTerms>,
    /// The data file's equations.
    pub fit: Fit,
    /// All records, least squares, each on its own.
    pub all_records: Option<Fit>,
    pub thesis: Option<Thesis>,
    /// Negative coefficients, printed on stderr and kept in summary.json.
    pub warnings: Vec<String>,
}

fn positive(key: &str, v: f64) -> Result<(), AnalysisError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(AnalysisError::Invalid(format!("{key} = {v}: must be a positive finite number")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), AnalysisError> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(AnalysisError::Invalid(format!("{key} = {v}: must be zero or a positive finite number")))
    }
}

fn fraction(key: &str, v: f64) -> Result<(), AnalysisError> {
    if v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(AnalysisError::Invalid(format!("{key} = {v}: must be in (0, 1]")))
    }
}

/// Parses and checks a data file's text; `origin` names it in messages.
pub fn parse(text: &str, origin: &str) -> Result<DataFile, AnalysisError> {
    let d: DataFile = toml::from_str(text)
        .map_err(|e| AnalysisError::Toml { origin: origin.to_string(), message: e.to_string() })?;
    let at = |e: AnalysisError| AnalysisError::At { at: origin.to_string(), source: Box::new(e) };
    fraction("drive.eta_gearbox", d.drive.eta_gearbox).map_err(at)?;
    fraction("drive.eta_coupling", d.drive.eta_coupling).map_err(at)?;
    fraction("drive.eta_sprocket", d.drive.eta_sprocket).map_err(at)?;
    fraction("drive.eta_motor", d.drive.eta_motor).map_err(at)?;
    positive("conveyor.face_length_m", d.conveyor.face_length_m).map_err(at)?;
    positive("conveyor.chain_length_m", d.conveyor.chain_length_m).map_err(at)?;
    positive("conveyor.chain_density_kg_per_m", d.conveyor.chain_density_kg_per_m).map_err(at)?;
    positive("conveyor.chain_speed_m_per_s", d.conveyor.chain_speed_m_per_s).map_err(at)?;
    positive("conveyor.g", d.conveyor.g).map_err(at)?;
    if !(d.conveyor.gradient.is_finite() && d.conveyor.gradient.abs() < 1.0) {
        return Err(at(AnalysisError::Invalid(format!(
            "conveyor.gradient = {}: must be a rise over run between -1 and 1 (4 % is 0.04)",
            d.conveyor.gradient
        ))));
    }
    if !(0.0..1.0).contains(&d.conveyor.carry_back) {
        return Err(at(AnalysisError::Invalid(format!(
            "conveyor.carry_back = {}: must be a fraction in [0, 1)",
            d.conveyor.carry_back
        ))));
    }
    positive("material.density_kg_per_m3", d.material.density_kg_per_m3).map_err(at)?;
    fraction("material.loading_efficiency", d.material.loading_efficiency).map_err(at)?;
    if d.records.is_empty() {
        return Err(at(AnalysisError::Invalid("there is no [[record]]".to_string())));
    }
    for (i, r) in d.records.iter().enumerate() {
        let key = |k: &str| format!("record[{}] (\"{}\").{k}", i + 1, r.name);
        if r.name.trim().is_empty() {
            return Err(at(AnalysisError::Invalid(format!(
                "record[{}].name = \"{}\": must not be empty",
                i + 1,
                r.name
            ))));
        }
        if d.records[..i].iter().any(|q| q.name == r.name) {
            return Err(at(AnalysisError::Invalid(format!(
                "record[{}].name = \"{}\": another record has that name",
                i + 1,
                r.name
            ))));
        }
        non_negative(&key("power_mg_kw"), r.power_mg_kw).map_err(at)?;
        non_negative(&key("power_tg_kw"), r.power_tg_kw).map_err(at)?;
        if let Some(t) = r.power_total_kw {
            non_negative(&key("power_total_kw"), t).map_err(at)?;
            if (t - r.power_mg_kw - r.power_tg_kw).abs() > 0.5 {
                return Err(at(AnalysisError::Invalid(format!(
                    "{} = {t}: the table's total differs from power_mg_kw + power_tg_kw = {}",
                    key("power_total_kw"),
                    r.power_mg_kw + r.power_tg_kw
                ))));
            }
        }
        non_negative(&key("top_loaded_length_m"), r.top_loaded_length_m).map_err(at)?;
        non_negative(&key("bottom_loaded_length_m"), r.bottom_loaded_length_m).map_err(at)?;
        if r.top_loaded_length_m > d.conveyor.face_length_m
            || r.bottom_loaded_length_m > d.conveyor.face_length_m
        {
            return Err(at(AnalysisError::Invalid(format!(
                "{}: a loaded length ({} m top, {} m bottom) exceeds conveyor.face_length_m = {}",
                key("top_loaded_length_m"),
                r.top_loaded_length_m,
                r.bottom_loaded_length_m,
                d.conveyor.face_length_m
            ))));
        }
        match &r.cut {
            Some(c) => {
                positive(&key("cut.web_m"), c.web_m).map_err(at)?;
                positive(&key("cut.height_m"), c.height_m).map_err(at)?;
                positive(&key("cut.shearer_speed_m_per_min"), c.shearer_speed_m_per_min).map_err(at)?;
                let v_sh = c.shearer_speed_m_per_min / 60.0;
                if c.toward_mg && v_sh >= d.conveyor.chain_speed_m_per_s {
                    return Err(at(AnalysisError::Invalid(format!(
                        "{} = {}: the shearer must be slower than the chain ({} m/s)",
                        key("cut.shearer_speed_m_per_min"),
                        num(c.shearer_speed_m_per_min),
                        d.conveyor.chain_speed_m_per_s
                    ))));
                }
            }
            None if r.top_loaded_length_m > 0.0 || r.bottom_loaded_length_m > 0.0 => {
                return Err(at(AnalysisError::Invalid(format!(
                    "{}: the record carries coal, so it needs a [record.cut] table",
                    key("cut")
                ))));
            }
            None => {}
        }
    }
    let names: Vec<&str> = d.records.iter().map(|r| r.name.as_str()).collect();
    for (i, e) in d.equations.iter().enumerate() {
        for (k, v) in [("plus", Some(&e.plus)), ("minus", e.minus.as_ref())] {
            if let Some(v) = v {
                if !names.contains(&v.as_str()) {
                    return Err(at(AnalysisError::Invalid(format!(
                        "equation[{}] (\"{}\").{k} = \"{v}\": there is no record of that name; the records are: {}",
                        i + 1,
                        e.name,
                        names.join(", ")
                    ))));
                }
            }
        }
    }
    if let Some(t) = &d.thesis {
        for (k, v) in [
            ("thesis.mu_chain", t.mu_chain),
            ("thesis.mu_coal", t.mu_coal),
            ("thesis.mu_carry_back", t.mu_carry_back),
        ] {
            non_negative(k, v).map_err(at)?;
        }
    }
    Ok(d)
}

/// Reads and checks a data file.
pub fn load(path: &Path) -> Result<DataFile, AnalysisError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| AnalysisError::Read { path: path.to_path_buf(), source })?;
    parse(&text, &path.display().to_string())
}

fn terms(d: &DataFile, r: &Record, eta: f64, alpha: f64, m_chain: f64) -> RecordTerms {
    let c = &d.conveyor;
    let v = c.chain_speed_m_per_s;
    let power_kw = r.power_mg_kw + r.power_tg_kw;
    let chain_power_w = eta * power_kw * 1e3;
    let force_n = chain_power_w / v;
    let (rate, per_m) = match &r.cut {
        Some(cut) => {
            let v_sh = cut.shearer_speed_m_per_min / 60.0;
            // B.13: dm/dt = eta_l rho H w v_sh; B.14: m_l = dm/dt / (speed of the chain relative to the shearer).
            let rate = d.material.loading_efficiency
                * d.material.density_kg_per_m3
                * cut.height_m
                * cut.web_m
                * v_sh;
            let rel = if cut.toward_mg { v - v_sh } else { v + v_sh };
            (rate, rate / rel)
        }
        None => (0.0, 0.0),
    };
    let m_top = per_m * r.top_loaded_length_m;
    let m_bottom = c.carry_back * per_m * r.bottom_loaded_length_m;
    let gc = c.g * alpha.cos();
    let gs = c.g * alpha.sin();
    RecordTerms {
        name: r.name.clone(),
        power_kw,
        chain_power_w,
        force_n,
        loading_rate_kg_per_s: rate,
        loaded_kg_per_m: per_m,
        m_top_kg: m_top,
        m_bottom_kg: m_bottom,
        row: [m_chain * gc, m_top * gc, m_bottom * gc],
        // The top race runs downhill (gravity helps), the bottom race uphill.
        gravity_n: (m_bottom - m_top) * gs,
    }
}

/// `v` for a message: in exponent notation when very large or very small (1e308, not 309 digits).
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-6..1e15).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Fails when a term of record `i` is not finite (an input so large that a product overflows): the
/// message names the record, the term and the inputs it comes from, with their values.
fn check_terms(d: &DataFile, i: usize, r: &Record, t: &RecordTerms) -> Result<(), AnalysisError> {
    let c = &d.conveyor;
    let cut = |f: fn(&Cut) -> f64| r.cut.as_ref().map_or(0.0, f);
    let cut_inputs = || {
        format!(
            "cut.shearer_speed_m_per_min = {}, cut.web_m = {}, cut.height_m = {}, material.density_kg_per_m3 = {}",
            num(cut(|c| c.shearer_speed_m_per_min)),
            num(cut(|c| c.web_m)),
            num(cut(|c| c.height_m)),
            num(d.material.density_kg_per_m3)
        )
    };
    let checks: [(&str, f64, String); 6] = [
        (
            "the force on the chain eta P / v",
            t.force_n,
            format!(
                "power_mg_kw = {}, power_tg_kw = {}, conveyor.chain_speed_m_per_s = {}",
                num(r.power_mg_kw),
                num(r.power_tg_kw),
                num(c.chain_speed_m_per_s)
            ),
        ),
        ("the loading rate dm/dt", t.loading_rate_kg_per_s, cut_inputs()),
        ("the loaded mass per metre m_l", t.loaded_kg_per_m, cut_inputs()),
        (
            "the coal mass on the top race",
            t.m_top_kg,
            format!("{}, top_loaded_length_m = {}", cut_inputs(), num(r.top_loaded_length_m)),
        ),
        (
            "the carry-back mass on the bottom race",
            t.m_bottom_kg,
            format!("{}, bottom_loaded_length_m = {}", cut_inputs(), num(r.bottom_loaded_length_m)),
        ),
        (
            "the chain's friction term m_chain g cos(a)",
            t.row[0],
            format!(
                "conveyor.chain_density_kg_per_m = {}, conveyor.chain_length_m = {}, conveyor.g = {}",
                num(c.chain_density_kg_per_m),
                num(c.chain_length_m),
                num(c.g)
            ),
        ),
    ];
    let bad = checks
        .iter()
        .find(|(_, v, _)| !v.is_finite())
        .map(|(what, v, from)| (*what, *v, from.clone()))
        .or_else(|| {
            let rest = [t.row[1], t.row[2], t.gravity_n];
            rest.iter().find(|v| !v.is_finite()).map(|&v| ("a gravity or friction term", v, cut_inputs()))
        });
    match bad {
        None => Ok(()),
        Some((what, v, from)) => Err(AnalysisError::Invalid(format!(
            "record[{}] (\"{}\"): {what} is {v}, from {from}: a value is far too large (or the combination overflows); check the record's and the conveyor's values and their units",
            i + 1,
            r.name
        ))),
    }
}

/// The most QR sweeps the SVD of [`solve`] may take; a 3-column system converges in a few dozen.
const SVD_MAX_ITERATIONS: usize = 1000;

/// Solves `rows` (each `(label, row, rhs)`) for the coefficients, least squares when overdetermined.
fn solve(label: &str, rows: &[(String, [f64; 3], f64)], force_to_kw: f64) -> Result<Fit, AnalysisError> {
    for (j, name) in COEFFICIENTS.iter().enumerate() {
        if rows.iter().all(|r| r.1[j] == 0.0) {
            return Err(AnalysisError::Invalid(format!(
                "{label}: no equation involves {name} (no record with {}); the coefficient cannot be identified",
                ["chain", "coal on the top race", "carry-back on the bottom race"][j]
            )));
        }
    }
    let n = rows.len();
    // Scale the columns so the rank test is meaningful.
    let scales: Vec<f64> = (0..3).map(|j| rows.iter().fold(0.0_f64, |a, r| a.max(r.1[j].abs()))).collect();
    let a = DMatrix::from_fn(n, 3, |i, j| rows[i].1[j] / scales[j]);
    let b = DVector::from_iterator(n, rows.iter().map(|r| r.2));
    // The SVD does not converge on values that are not finite; `try_svd` (with the tolerance of
    // `svd`) also caps its iterations.
    if let Some((i, j)) =
        (0..n).flat_map(|i| (0..3).map(move |j| (i, j))).find(|&(i, j)| !a[(i, j)].is_finite())
    {
        return Err(AnalysisError::Invalid(format!(
            "{label}: equation {} (\"{}\") has a coefficient of {} that is {}: a value of the data file is far too large or too small",
            i + 1,
            rows[i].0,
            COEFFICIENTS[j],
            a[(i, j)]
        )));
    }
    if let Some(i) = (0..n).find(|&i| !b[i].is_finite()) {
        return Err(AnalysisError::Invalid(format!(
            "{label}: equation {} (\"{}\") has a right-hand side (force) of {}: a value of the data file is far too large",
            i + 1,
            rows[i].0,
            b[i]
        )));
    }
    let svd = a.clone().try_svd(true, true, 5.0 * f64::EPSILON, SVD_MAX_ITERATIONS).ok_or_else(|| {
        AnalysisError::Invalid(format!(
            "{label}: the singular value decomposition of the {n} equations did not converge in {SVD_MAX_ITERATIONS} iterations; check the data file's values"
        ))
    })?;
    let smax = svd.singular_values.max();
    let rank = svd.singular_values.iter().filter(|&&s| s > 1e-10 * smax).count();
    if rank < 3 {
        return Err(AnalysisError::Invalid(format!("{label}: the {n} equations determine only {rank} of the 3 coefficients (they are not independent)")));
    }
    let y = svd.solve(&b, 1e-12 * smax).map_err(|e| AnalysisError::Invalid(format!("{label}: {e}")))?;
    let mu = [y[0] / scales[0], y[1] / scales[1], y[2] / scales[2]];
    let r = &a * &y - &b;
    Ok(Fit {
        label: label.to_string(),
        equations: rows.iter().map(|r| r.0.clone()).collect(),
        mu,
        residual_kw: r.iter().map(|f| -f * force_to_kw).collect(),
        rank,
    })
}

/// Identifies the coefficients from a checked data file.
pub fn identify(d: &DataFile) -> Result<Identification, AnalysisError> {
    let eta = d.drive.eta_motor * d.drive.eta_gearbox * d.drive.eta_coupling * d.drive.eta_sprocket;
    let alpha = d.conveyor.gradient.atan();
    let m_chain = d.conveyor.chain_density_kg_per_m * d.conveyor.chain_length_m;
    let records: Vec<RecordTerms> = d.records.iter().map(|r| terms(d, r, eta, alpha, m_chain)).collect();
    for (i, (r, t)) in d.records.iter().zip(&records).enumerate() {
        check_terms(d, i, r, t)?;
    }
    let by_name = |n: &str| records.iter().find(|r| r.name == n).expect("checked in parse");
    // Force on the chain (N) back to motor power (kW).
    let force_to_kw = d.conveyor.chain_speed_m_per_s / eta / 1e3;
    let row_of = |r: &RecordTerms| (r.row, r.force_n - r.gravity_n);
    let eq_rows: Vec<(String, [f64; 3], f64)> = if d.equations.is_empty() {
        records.iter().map(|r| (r.name.clone(), row_of(r).0, row_of(r).1)).collect()
    } else {
        d.equations
            .iter()
            .map(|e| {
                let (mut row, mut rhs) = row_of(by_name(&e.plus));
                let mut label = format!("{}: {}", e.name, e.plus);
                if let Some(m) = &e.minus {
                    let (r2, b2) = row_of(by_name(m));
                    for j in 0..3 {
                        row[j] -= r2[j];
                    }
                    rhs -= b2;
                    label.push_str(&format!(" - {m}"));
                }
                (label, row, rhs)
            })
            .collect()
    };
    let fit = solve("the [[equation]] set", &eq_rows, force_to_kw)?;
    check_fit(d, &fit, m_chain)?;
    let all_rows: Vec<(String, [f64; 3], f64)> =
        records.iter().map(|r| (r.name.clone(), row_of(r).0, row_of(r).1)).collect();
    let all_records = if d.equations.is_empty() {
        None
    } else {
        solve("all records, least squares", &all_rows, force_to_kw)
            .ok()
            .filter(|f| check_fit(d, f, m_chain).is_ok())
    };
    let warnings = std::iter::once(&fit).chain(all_records.as_ref()).flat_map(negative_warnings).collect();
    Ok(Identification {
        title: d.title.clone(),
        eta,
        alpha_rad: alpha,
        m_chain_kg: m_chain,
        records,
        fit,
        all_records,
        thesis: d.thesis.clone(),
        warnings,
    })
}

/// Fails when a fitted coefficient or residual is not finite, naming the inputs it comes from: a
/// term so small that dividing by it overflows (a chain density of 1e-320 kg/m gives
/// `mu_chain = inf`).
fn check_fit(d: &DataFile, f: &Fit, m_chain: f64) -> Result<(), AnalysisError> {
    let c = &d.conveyor;
    let from = |j: usize| {
        match j {
        0 => format!(
            "the chain mass {} kg = conveyor.chain_density_kg_per_m = {} times conveyor.chain_length_m = {}",
            num(m_chain),
            num(c.chain_density_kg_per_m),
            num(c.chain_length_m)
        ),
        1 => format!(
            "the coal on the top race (the cuts' web, height and shearer speed, material.density_kg_per_m3 = {})",
            num(d.material.density_kg_per_m3)
        ),
        _ => format!(
            "the carry-back on the bottom race (conveyor.carry_back = {} and the cuts)",
            num(c.carry_back)
        ),
    }
    };
    if let Some(j) = (0..3).find(|&j| !f.mu[j].is_finite()) {
        return Err(AnalysisError::Invalid(format!(
            "{}: {} comes out as {}: the force it multiplies, from {}, is too small to divide by; check those values and their units",
            f.label,
            COEFFICIENTS[j],
            f.mu[j],
            from(j)
        )));
    }
    if let Some((e, r)) = f.equations.iter().zip(&f.residual_kw).find(|(_, r)| !r.is_finite()) {
        return Err(AnalysisError::Invalid(format!(
            "{}: the residual of \"{e}\" is {r} kW: a value of the data file is far too large or too small",
            f.label
        )));
    }
    Ok(())
}

/// A warning for each negative coefficient of `f`: friction that drives the chain is not physical,
/// and usually means a power reading or a loaded length is wrong.
fn negative_warnings(f: &Fit) -> Vec<String> {
    (0..3)
        .filter(|&j| f.mu[j] < 0.0)
        .map(|j| {
            format!(
                "{}: {} = {:.4} is negative, which no friction can be; check the records' powers and loaded lengths",
                f.label,
                COEFFICIENTS[j],
                f.mu[j]
            )
        })
        .collect()
}

impl Identification {
    fn thesis_values(&self) -> Option<[f64; 3]> {
        self.thesis.as_ref().map(|t| [t.mu_chain, t.mu_coal, t.mu_carry_back])
    }

    pub fn report(&self) -> String {
        let mut s = String::new();
        if !self.title.is_empty() {
            s.push_str(&format!("{}\n", self.title));
        }
        s.push_str(&format!(
            "  drive efficiency eta = {:.6}; gradient angle {:.4} deg; chain mass {:.0} kg\n",
            self.eta,
            self.alpha_rad.to_degrees(),
            self.m_chain_kg
        ));
        s.push_str(
            "  record                        P [kW]   eta*P [kW]  F=eta*P/v [kN]  dm/dt [kg/s]  m_l [kg/m]  m_top [kg]  m_bottom [kg]\n",
        );
        for r in &self.records {
            s.push_str(&format!(
                "  {:<28} {:>7.1} {:>11.2} {:>14.3} {:>13.1} {:>11.2} {:>11.0} {:>14.1}\n",
                r.name,
                r.power_kw,
                r.chain_power_w / 1e3,
                r.force_n / 1e3,
                r.loading_rate_kg_per_s,
                r.loaded_kg_per_m,
                r.m_top_kg,
                r.m_bottom_kg
            ));
        }
        let th = self.thesis_values();
        let mut fit_table = |f: &Fit| {
            s.push_str(&format!("\n  {} ({} equations):\n", f.label, f.equations.len()));
            for (e, r) in f.equations.iter().zip(&f.residual_kw) {
                s.push_str(&format!("    {e:<60} residual {r:+.2} kW\n"));
            }
            s.push_str("    coefficient       identified   thesis (Table 6.3)   difference\n");
            for j in 0..3 {
                match th {
                    Some(t) => s.push_str(&format!(
                        "    {:<16}  {:>10.4}   {:>18.2}   {:+.4} ({:+.1} %)\n",
                        COEFFICIENTS[j],
                        f.mu[j],
                        t[j],
                        f.mu[j] - t[j],
                        (f.mu[j] - t[j]) / t[j] * 100.0
                    )),
                    None => s.push_str(&format!("    {:<16}  {:>10.4}\n", COEFFICIENTS[j], f.mu[j])),
                }
            }
        };
        fit_table(&self.fit);
        if let Some(a) = &self.all_records {
            fit_table(a);
        }
        s
    }

    pub fn csv(&self) -> String {
        let th = self.thesis_values();
        let mut s = String::from("fit,coefficient,identified,thesis,difference\n");
        for f in std::iter::once(&self.fit).chain(self.all_records.as_ref()) {
            for j in 0..3 {
                let (t, dlt) = match th {
                    Some(t) => (format!("{}", t[j]), format!("{}", f.mu[j] - t[j])),
                    None => (String::new(), String::new()),
                };
                s.push_str(&format!("{},{},{},{},{}\n", f.label, COEFFICIENTS[j], f.mu[j], t, dlt));
            }
        }
        s
    }

    pub fn summary(&self) -> serde_json::Value {
        let fit_json = |f: &Fit| {
            serde_json::json!({
                "label": f.label,
                "equations": f.equations,
                "residual_kW": f.residual_kw,
                "mu_chain": f.mu[0], "mu_coal": f.mu[1], "mu_carry_back": f.mu[2],
            })
        };
        serde_json::json!({
            "title": self.title,
            "drive_efficiency": self.eta,
            "gradient_angle_rad": self.alpha_rad,
            "chain_mass_kg": self.m_chain_kg,
            "records": self.records.iter().map(|r| serde_json::json!({
                "name": r.name, "power_kW": r.power_kw, "chain_power_W": r.chain_power_w, "force_N": r.force_n,
                "loading_rate_kg_per_s": r.loading_rate_kg_per_s, "loaded_kg_per_m": r.loaded_kg_per_m,
                "m_top_kg": r.m_top_kg, "m_bottom_kg": r.m_bottom_kg, "gravity_N": r.gravity_n
            })).collect::<Vec<_>>(),
            "fit": fit_json(&self.fit),
            "all_records_least_squares": self.all_records.as_ref().map(fit_json),
            "thesis": self.thesis.as_ref().map(|t| serde_json::json!({
                "source": t.source, "mu_chain": t.mu_chain, "mu_coal": t.mu_coal, "mu_carry_back": t.mu_carry_back
            })),
            "warnings": self.warnings,
        })
    }
}

/// Runs `afc identify FILE` and writes `results/identify/` (or `out`): `coefficients.csv`,
/// `summary.json` and the input as `input.toml`.
pub fn run(file: &Path, out: Option<&Path>) -> Result<String, AnalysisError> {
    let text = std::fs::read_to_string(file)
        .map_err(|source| AnalysisError::Read { path: file.to_path_buf(), source })?;
    let d = parse(&text, &file.display().to_string())?;
    let id = identify(&d)?;
    for w in &id.warnings {
        eprintln!("warning: {w}");
    }
    let dest: PathBuf = out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("results/identify"));
    let summary = serde_json::to_string_pretty(&id.summary())?;
    let csv = id.csv();
    write_atomically(&dest, |dir| {
        crate::output::write_file(dir, "coefficients.csv", &csv)?;
        crate::output::write_file(dir, "summary.json", &summary)?;
        crate::output::write_file(dir, "input.toml", &text)
    })?;
    let mut r = id.report();
    r.push_str(&format!("\nwrote {}\n", dest.display()));
    Ok(r)
}
