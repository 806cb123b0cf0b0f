//! Physical dimensions and the units of the model language.
//!
//! This module owns [`Dim`] (a product of powers of the seven SI base dimensions, with exponents in
//! halves because `sqrt` exists), the table of named units (all coherent SI, scale 1), the
//! resolution of a written [`UnitExpr`] into a [`Unit`] ([`resolve_unit`]), and the readable display
//! of a dimension (`kg*m^2/s^2 (J or N*m)`). It knows nothing of models beyond the question, asked
//! through a callback, whether a `pu(BASE)` base is a parameter or let.

use std::fmt;
use std::ops::{Div, Mul};

use crate::ast::{Ident, UnitExpr};
use crate::diagnostic::Diagnostic;
use crate::files::FileId;

/// The symbols of the SI base dimensions, in the order [`Dim`] stores their exponents.
pub const BASE_SYMBOLS: [&str; 7] = ["kg", "m", "s", "A", "K", "mol", "cd"];

/// A physical dimension: the exponent of each SI base dimension (kg, m, s, A, K, mol, cd).
///
/// Exponents are stored doubled, so that half-integer exponents (from `sqrt`) are exact: `m^(1/2)`
/// is stored as 1, `m^2` as 4. Radians and steradians are dimensionless, as in SI.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Dim {
    doubled: [i32; 7],
}

impl Dim {
    /// The dimension of a plain number (and of `rad`, `sr`, and `pu(..)` quantities).
    pub const ONE: Dim = Dim { doubled: [0; 7] };

    /// A dimension from integer exponents of kg, m, s, A, K, mol, cd.
    pub const fn new(exponents: [i32; 7]) -> Dim {
        let mut doubled = [0; 7];
        let mut i = 0;
        while i < 7 {
            doubled[i] = exponents[i] * 2;
            i += 1;
        }
        Dim { doubled }
    }

    /// The dimension of time, the unit of the built-in `t`.
    pub const fn time() -> Dim {
        Dim::new([0, 0, 1, 0, 0, 0, 0])
    }

    /// Energy, J = kg*m^2/s^2: the unit of kinetic and potential energy and of virtual work.
    pub const fn energy() -> Dim {
        Dim::new([1, 2, -2, 0, 0, 0, 0])
    }

    /// Power, W = kg*m^2/s^3: the unit of a dissipation function.
    pub const fn power() -> Dim {
        Dim::new([1, 2, -3, 0, 0, 0, 0])
    }

    /// Whether this is the dimension of a plain number.
    pub fn is_dimensionless(&self) -> bool {
        self.doubled == [0; 7]
    }

    /// The exponent of base dimension `i` (0 = kg, ..., 6 = cd) as a numerator over 2.
    pub fn doubled_exponent(&self, i: usize) -> i32 {
        self.doubled.get(i).copied().unwrap_or(0)
    }

    /// The dimension of `1/self`.
    pub fn recip(self) -> Dim {
        let mut doubled = self.doubled;
        for d in doubled.iter_mut() {
            *d = d.saturating_neg();
        }
        Dim { doubled }
    }

    /// The dimension raised to an integer power.
    pub fn powi(self, k: i32) -> Dim {
        let mut doubled = self.doubled;
        for d in doubled.iter_mut() {
            *d = d.saturating_mul(k);
        }
        Dim { doubled }
    }

    /// The dimension raised to a real power, if every resulting exponent is a multiple of 1/2.
    pub fn powf(self, k: f64) -> Option<Dim> {
        if !k.is_finite() {
            return if self.is_dimensionless() { Some(self) } else { None };
        }
        let mut doubled = self.doubled;
        for d in doubled.iter_mut() {
            let x = f64::from(*d) * k;
            let r = x.round();
            if (x - r).abs() > 1e-9 || r.abs() > f64::from(i32::MAX / 2) {
                return None;
            }
            // The value is integral and in range, so the conversion is exact.
            *d = r as i32;
        }
        Some(Dim { doubled })
    }

    /// The dimension of a square root, if every exponent halves to a multiple of 1/2.
    pub fn sqrt(self) -> Option<Dim> {
        let mut doubled = self.doubled;
        for d in doubled.iter_mut() {
            if *d % 2 != 0 {
                return None;
            }
            *d /= 2;
        }
        Some(Dim { doubled })
    }

    /// The dimension in base units only, such as `kg*m^2/s^2`, `1/s` or `1`.
    pub fn base_form(&self) -> String {
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (i, &d) in self.doubled.iter().enumerate() {
            if d > 0 {
                num.push(power_text(BASE_SYMBOLS[i], d));
            } else if d < 0 {
                den.push(power_text(BASE_SYMBOLS[i], d.saturating_neg()));
            }
        }
        let mut out = if num.is_empty() { "1".to_string() } else { num.join("*") };
        match den.len() {
            0 => {}
            1 => {
                out.push('/');
                out.push_str(&den[0]);
            }
            _ => {
                out.push_str("/(");
                out.push_str(&den.join("*"));
                out.push(')');
            }
        }
        out
    }

    /// The named units this dimension is usually written as, such as `J or N*m`, if any fits.
    pub fn common_name(&self) -> Option<&'static str> {
        COMMON_NAMES.iter().find(|(_, d)| d == self).map(|(n, _)| *n)
    }
}

/// The text of `sym` raised to a doubled exponent `d > 0`: `m`, `m^2`, `m^(1/2)`, `m^(3/2)`.
fn power_text(sym: &str, d: i32) -> String {
    if d == 2 {
        sym.to_string()
    } else if d % 2 == 0 {
        format!("{sym}^{}", d / 2)
    } else {
        format!("{sym}^({d}/2)")
    }
}

/// The names shown in parentheses after a dimension's base form, where one fits.
const COMMON_NAMES: [(&str, Dim); 14] = [
    ("N", Dim::new([1, 1, -2, 0, 0, 0, 0])),
    ("J or N*m", Dim::new([1, 2, -2, 0, 0, 0, 0])),
    ("W", Dim::new([1, 2, -3, 0, 0, 0, 0])),
    ("N*m*s", Dim::new([1, 2, -1, 0, 0, 0, 0])),
    ("V", Dim::new([1, 2, -3, -1, 0, 0, 0])),
    ("ohm", Dim::new([1, 2, -3, -2, 0, 0, 0])),
    ("Pa", Dim::new([1, -1, -2, 0, 0, 0, 0])),
    ("C", Dim::new([0, 0, 1, 1, 0, 0, 0])),
    ("F", Dim::new([-1, -2, 4, 2, 0, 0, 0])),
    ("H", Dim::new([1, 2, -2, -2, 0, 0, 0])),
    ("Wb or V*s", Dim::new([1, 2, -2, -1, 0, 0, 0])),
    ("T", Dim::new([1, 0, -2, -1, 0, 0, 0])),
    ("S", Dim::new([-1, -2, 3, 2, 0, 0, 0])),
    ("rad/s or Hz", Dim::new([0, 0, -1, 0, 0, 0, 0])),
];

impl Mul for Dim {
    type Output = Dim;

    /// The dimension of a product.
    fn mul(self, other: Dim) -> Dim {
        let mut doubled = self.doubled;
        for (d, o) in doubled.iter_mut().zip(other.doubled) {
            *d = d.saturating_add(o);
        }
        Dim { doubled }
    }
}

impl Div for Dim {
    type Output = Dim;

    /// The dimension of a quotient.
    fn div(self, other: Dim) -> Dim {
        let mut doubled = self.doubled;
        for (d, o) in doubled.iter_mut().zip(other.doubled) {
            *d = d.saturating_sub(o);
        }
        Dim { doubled }
    }
}

impl fmt::Display for Dim {
    /// Shows the base form with a common name in parentheses where one fits:
    /// `kg*m^2/s^2 (J or N*m)`, `1/s (rad/s or Hz)`, `m/s`, `1`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.base_form())?;
        if let Some(name) = self.common_name() {
            write!(f, " ({name})")?;
        }
        Ok(())
    }
}

/// The named units of the language, each with its dimension; all are coherent SI with scale 1.
pub const NAMED_UNITS: [(&str, Dim); 22] = [
    ("rad", Dim::ONE),
    ("sr", Dim::ONE),
    ("s", Dim::new([0, 0, 1, 0, 0, 0, 0])),
    ("m", Dim::new([0, 1, 0, 0, 0, 0, 0])),
    ("kg", Dim::new([1, 0, 0, 0, 0, 0, 0])),
    ("A", Dim::new([0, 0, 0, 1, 0, 0, 0])),
    ("K", Dim::new([0, 0, 0, 0, 1, 0, 0])),
    ("mol", Dim::new([0, 0, 0, 0, 0, 1, 0])),
    ("cd", Dim::new([0, 0, 0, 0, 0, 0, 1])),
    ("N", Dim::new([1, 1, -2, 0, 0, 0, 0])),
    ("J", Dim::new([1, 2, -2, 0, 0, 0, 0])),
    ("W", Dim::new([1, 2, -3, 0, 0, 0, 0])),
    ("V", Dim::new([1, 2, -3, -1, 0, 0, 0])),
    ("ohm", Dim::new([1, 2, -3, -2, 0, 0, 0])),
    ("Hz", Dim::new([0, 0, -1, 0, 0, 0, 0])),
    ("Pa", Dim::new([1, -1, -2, 0, 0, 0, 0])),
    ("C", Dim::new([0, 0, 1, 1, 0, 0, 0])),
    ("F", Dim::new([-1, -2, 4, 2, 0, 0, 0])),
    ("H", Dim::new([1, 2, -2, -2, 0, 0, 0])),
    ("Wb", Dim::new([1, 2, -2, -1, 0, 0, 0])),
    ("T", Dim::new([1, 0, -2, -1, 0, 0, 0])),
    ("S", Dim::new([-1, -2, 3, 2, 0, 0, 0])),
];

/// The dimension of a named unit; `1` is the plain number.
pub fn named_unit(name: &str) -> Option<Dim> {
    if name == "1" {
        return Some(Dim::ONE);
    }
    NAMED_UNITS.iter().find(|(n, _)| *n == name).map(|(_, d)| *d)
}

/// A resolved unit: its dimension and, for `pu(BASE)`, the base it is measured against.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Unit {
    pub dim: Dim,
    /// `Some(BASE)` for a per-unit quantity `pu(BASE)`, which is dimensionless.
    pub per_unit_base: Option<String>,
}

impl Unit {
    /// A unit of the given dimension that is not per unit.
    pub fn of(dim: Dim) -> Unit {
        Unit { dim, per_unit_base: None }
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.per_unit_base {
            Some(base) => write!(f, "pu({base})"),
            None => self.dim.fmt(f),
        }
    }
}

/// Resolves a written unit. `is_base(NAME)` says whether `NAME` may be the base of `pu(NAME)`,
/// that is whether it is a parameter or let of the model the unit is written in.
///
/// `pu(BASE)` must be the whole unit: a per-unit quantity has no other unit to combine with.
pub fn resolve_unit(
    file: FileId,
    unit: &UnitExpr,
    is_base: &dyn Fn(&str) -> bool,
) -> Result<Unit, Diagnostic> {
    if let UnitExpr::PerUnit(base, _) = unit {
        if !is_base(&base.name) {
            return Err(Diagnostic::error(
                file,
                base.span,
                format!("`pu({})`: `{}` is not a parameter or let of this model", base.name, base.name),
            )
            .with_label("expected the name of a parameter or let")
            .with_note(
                "a per-unit quantity is measured against a base value declared in the same model, \
                 as in `let Z_b: ohm = ...` and `pu(Z_b)`",
            ));
        }
        return Ok(Unit { dim: Dim::ONE, per_unit_base: Some(base.name.clone()) });
    }
    Ok(Unit::of(resolve_dim(file, unit)?))
}

/// The dimension of a unit expression that is not a whole `pu(..)`.
fn resolve_dim(file: FileId, unit: &UnitExpr) -> Result<Dim, Diagnostic> {
    match unit {
        UnitExpr::One(_) => Ok(Dim::ONE),
        UnitExpr::Named(id) => named_unit(&id.name).ok_or_else(|| unknown_unit(file, id)),
        UnitExpr::Mul(a, b, _) => Ok(resolve_dim(file, a)? * resolve_dim(file, b)?),
        UnitExpr::Div(a, b, _) => Ok(resolve_dim(file, a)? / resolve_dim(file, b)?),
        UnitExpr::Pow(a, k, _) => Ok(resolve_dim(file, a)?.powi(*k)),
        UnitExpr::PerUnit(_, span) => Err(Diagnostic::error(file, *span, "`pu(..)` must be the whole unit")
            .with_label("expected `pu(BASE)` alone")
            .with_note("a per-unit quantity is dimensionless; it cannot be multiplied by another unit")),
    }
}

/// The diagnostic for a unit name that is not in the table, with a suggestion where one fits.
fn unknown_unit(file: FileId, id: &Ident) -> Diagnostic {
    let mut diag = Diagnostic::error(file, id.span, format!("unknown unit `{}`", id.name))
        .with_label("not a unit of the language");
    if let Some(split) = split_product(&id.name) {
        diag = diag.with_note(format!("did you mean `{split}`? products of units are written with `*`"));
    } else if let Some(close) = closest_unit(&id.name) {
        diag = diag.with_note(format!("did you mean `{close}`?"));
    } else {
        let names: Vec<&str> = NAMED_UNITS.iter().map(|(n, _)| *n).collect();
        diag = diag.with_note(format!("the named units are 1, {}", names.join(", ")));
    }
    diag
}

/// `Nm` as `N*m`: a name that is two named units written together.
fn split_product(name: &str) -> Option<String> {
    (1..name.len()).filter(|&i| name.is_char_boundary(i)).find_map(|i| {
        let (a, b) = name.split_at(i);
        (named_unit(a).is_some() && named_unit(b).is_some()).then(|| format!("{a}*{b}"))
    })
}

/// The named unit closest to `name` by edit distance, if it is within 2 and shorter than the name.
fn closest_unit(name: &str) -> Option<&'static str> {
    let len = name.chars().count();
    NAMED_UNITS
        .iter()
        .map(|(n, _)| (edit_distance(name, n), *n))
        .filter(|&(d, _)| d <= 2 && d < len)
        .min()
        .map(|(_, n)| n)
}

/// The Levenshtein distance between two strings, counted in characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_common_dimensions() {
        assert_eq!(Dim::energy().to_string(), "kg*m^2/s^2 (J or N*m)");
        assert_eq!(named_unit("Hz").map(|d| d.to_string()).as_deref(), Some("1/s (rad/s or Hz)"));
        assert_eq!(Dim::ONE.to_string(), "1");
        let v = named_unit("V").unwrap_or_default();
        assert_eq!(v.base_form(), "kg*m^2/(s^3*A)");
        let m = named_unit("m").unwrap_or_default();
        let half = m.sqrt();
        assert_eq!(half.map(|d| d.base_form()).as_deref(), Some("m^(1/2)"));
        assert_eq!(m.powf(0.5), half);
        // A quarter power is not representable.
        assert_eq!(half.and_then(Dim::sqrt), None);
        assert_eq!(m.powi(2).sqrt(), Some(m));
        assert_eq!(m.powf(0.3), None);
    }

    #[test]
    fn derived_units_agree() {
        let get = |n| named_unit(n).unwrap_or_default();
        assert_eq!(get("ohm"), get("V") / get("A"));
        assert_eq!(get("F"), get("C") / get("V"));
        assert_eq!(get("H"), get("ohm") * get("s"));
        assert_eq!(get("T"), get("Wb") / get("m").powi(2));
        assert_eq!(get("S"), get("ohm").recip());
        assert_eq!(get("J"), get("N") * get("m"));
        assert_eq!(get("W"), get("J") / get("s"));
    }
}
