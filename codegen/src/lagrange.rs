//! Lagrange's equations.
//!
//! From the summed kinetic energy `T`, potential energy `V`, Rayleigh dissipation `D`, virtual work
//! `W` and direct generalized forces of a flattened model, this module derives, for every
//! generalized coordinate `q_j` with speed `w_j`,
//!
//! ```text
//! d/dt(dL/dw_j) - dL/dq_j + dD/dw_j = Q_j,     L = T - V,     Q_j = dW/d(delta q_j) + forces on q_j
//! ```
//!
//! and turns them into first-order equations `der(q_j) = w_j`, `der(w_j) = a_j` with `M a = f`:
//! the mass matrix `M_jk = d2T/dw_j dw_k` comes out of the kinetic energy and is solved symbolically
//! (Gaussian elimination in a pivot order chosen on the default parameters), so that a constant
//! mass matrix costs nothing at run time beyond the shared subexpressions.

use model_dsl::ast::Span;
use model_dsl::diagnostic::Diagnostic;
use model_dsl::files::FileId;

use crate::diff::diff;
use crate::display::display;
use crate::expr::{eval, Arena, ExprId, Var};
use crate::ir::{Origin, ParamInfo};

/// Virtual displacement symbols are `Var::Sym(DELTA_BASE + k)`.
pub const DELTA_BASE: u32 = 1_000_000;

#[derive(Clone, Debug)]
pub struct CoordRef {
    /// The coordinate's state.
    pub q: u32,
    /// The speed's state.
    pub w: u32,
    pub origin: Origin,
}

/// The summed Lagrangian terms of all instances of a flattened model.
#[derive(Clone, Debug, Default)]
pub struct Lagrangian {
    pub coords: Vec<CoordRef>,
    pub kinetic: Vec<ExprId>,
    pub potential: Vec<ExprId>,
    pub dissipation: Vec<ExprId>,
    pub virtual_work: Vec<ExprId>,
    pub forces: Vec<(u32, ExprId)>,
    /// Coordinate state -> its virtual displacement symbol.
    pub delta_of: Vec<(u32, u32)>,
    pub span_origin: Option<Origin>,
    /// Where the (first) lagrangian block is, for diagnostics.
    pub file: Option<(FileId, Span)>,
}

/// The derived first-order equations, and readable notes for `afc model show`.
pub struct Derived {
    pub info: crate::ir::LagrangeInfo,
    pub equations: Vec<(u32, ExprId, Origin)>,
    pub notes: Vec<String>,
    /// The mass matrix, row-major, and the right-hand side `f` of `M a = f`.
    pub mass: Vec<ExprId>,
    pub forces: Vec<ExprId>,
}

/// The parts of Lagrange's equations before the solve: `M` (row-major) and the generalized forces.
pub struct Parts {
    pub mass: Vec<ExprId>,
    /// `Q_j` alone: virtual work and direct forces.
    pub generalized: Vec<ExprId>,
    /// `f_j = Q_j + dL/dq_j - dD/dw_j - sum_k d(dL/dw_j)/dq_k w_k`.
    pub f: Vec<ExprId>,
}

pub fn parts(arena: &mut Arena, lag: &Lagrangian) -> Result<Parts, String> {
    let t = arena.add_all(lag.kinetic.iter().copied());
    let v = arena.add_all(lag.potential.iter().copied());
    let d = arena.add_all(lag.dissipation.iter().copied());
    let w = arena.add_all(lag.virtual_work.iter().copied());
    for var in arena.free_vars(t) {
        if matches!(var, Var::Time | Var::Input(_)) {
            return Err("the kinetic energy may not depend on time or on inputs".into());
        }
    }
    let l = arena.sub(t, v);
    let n = lag.coords.len();
    let mut mass = Vec::with_capacity(n * n);
    let mut generalized = Vec::with_capacity(n);
    let mut f = Vec::with_capacity(n);
    for cj in &lag.coords {
        let pj = diff(arena, l, Var::State(cj.w));
        for ck in &lag.coords {
            let m = diff(arena, pj, Var::State(ck.w));
            for var in arena.free_vars(m) {
                if let Var::State(s) = var {
                    if lag.coords.iter().any(|c| c.w == s) {
                        return Err("the kinetic energy must be quadratic in the generalized speeds".into());
                    }
                }
            }
            mass.push(m);
        }
        // Generalized force from the virtual work, plus direct forces.
        let mut q_terms = Vec::new();
        if let Some(&(_, sym)) = lag.delta_of.iter().find(|(q, _)| *q == cj.q) {
            let qw = diff(arena, w, Var::Sym(sym));
            for &(_, other) in &lag.delta_of {
                let second = diff(arena, qw, Var::Sym(other));
                if arena.as_const(second) != Some(0.0) {
                    return Err("the virtual work must be linear in the virtual displacements".into());
                }
            }
            q_terms.push(qw);
        }
        for &(q, e) in &lag.forces {
            if q == cj.q {
                q_terms.push(e);
            }
        }
        let qj = arena.add_all(q_terms);
        generalized.push(qj);
        let dl_dq = diff(arena, l, Var::State(cj.q));
        let dd_dw = diff(arena, d, Var::State(cj.w));
        let mut terms = vec![qj, dl_dq, arena.neg(dd_dw)];
        for ck in &lag.coords {
            let dp = diff(arena, pj, Var::State(ck.q));
            let wk = arena.var(Var::State(ck.w));
            let term = arena.mul(dp, wk);
            terms.push(arena.neg(term));
        }
        f.push(arena.add_all(terms));
    }
    Ok(Parts { mass, generalized, f })
}

pub fn derive(
    arena: &mut Arena,
    lag: &Lagrangian,
    params: &[ParamInfo],
    names: &dyn Fn(Var) -> String,
) -> Result<Derived, Diagnostic> {
    let (file, span) = lag.file.unwrap_or((FileId(0), Span::default()));
    let err = |msg: String| Diagnostic::error(file, span, msg);
    let p = parts(arena, lag).map_err(err)?;
    let n = lag.coords.len();

    // Pivot order from the numeric mass matrix at the default parameters and a generic state.
    let mut values = |v: Var| -> f64 {
        match v {
            Var::Param(i) => params[i as usize].default,
            Var::State(s) => 0.37 + 0.11 * (s as f64),
            Var::Input(i) => 0.5 + 0.1 * (i as f64),
            Var::Time => 0.25,
            _ => 1.0,
        }
    };
    let mut m: Vec<f64> = p.mass.iter().map(|&e| eval(arena, e, &mut values, &[])).collect();
    let scale = m.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let mut perm: Vec<usize> = (0..n).collect();
    for col in 0..n {
        let best = (col..n)
            .max_by(|&a, &b| m[perm[a] * n + col].abs().total_cmp(&m[perm[b] * n + col].abs()))
            .unwrap_or(col);
        perm.swap(col, best);
        let pr = perm[col];
        let pv = m[pr * n + col];
        if !pv.is_finite() || pv.abs() <= 1e-12 * scale.max(f64::MIN_POSITIVE) {
            let coords: Vec<String> = lag.coords.iter().map(|c| names(Var::State(c.q))).collect();
            return Err(err(format!(
                "the mass matrix of this Lagrangian is singular at the default parameters: the kinetic energy \
                 does not determine the acceleration of `{}` (coordinates {})",
                names(Var::State(lag.coords[col].q)),
                coords.join(", ")
            ))
            .with_label("the kinetic energy of these coordinates")
            .with_note("every coordinate needs inertia: a speed that appears in no kinetic energy term cannot be accelerated"));
        }
        for &r in &perm[col + 1..] {
            let factor = m[r * n + col] / pv;
            for c in col..n {
                m[r * n + c] -= factor * m[pr * n + c];
            }
        }
    }

    // Symbolic Gaussian elimination in that pivot order.
    let mut a: Vec<ExprId> = p.mass.clone();
    let mut f = p.f.clone();
    for col in 0..n {
        let pr = perm[col];
        for &r in &perm[col + 1..] {
            let num = a[r * n + col];
            if arena.as_const(num) == Some(0.0) {
                continue;
            }
            let factor = arena.div(num, a[pr * n + col]);
            for c in col..n {
                let t = arena.mul(factor, a[pr * n + c]);
                a[r * n + c] = arena.sub(a[r * n + c], t);
            }
            let t = arena.mul(factor, f[pr]);
            f[r] = arena.sub(f[r], t);
        }
    }
    let mut acc = vec![arena.constant(0.0); n];
    for col in (0..n).rev() {
        let pr = perm[col];
        let mut rhs = f[pr];
        for c in col + 1..n {
            let t = arena.mul(a[pr * n + c], acc[c]);
            rhs = arena.sub(rhs, t);
        }
        acc[col] = arena.div(rhs, a[pr * n + col]);
    }

    let mut notes = Vec::new();
    for (j, cj) in lag.coords.iter().enumerate() {
        for (k, ck) in lag.coords.iter().enumerate() {
            notes.push(format!(
                "M[{}, {}] = {}",
                names(Var::State(cj.q)),
                names(Var::State(ck.q)),
                display(arena, p.mass[j * n + k], names)
            ));
        }
    }
    for (j, cj) in lag.coords.iter().enumerate() {
        notes.push(format!("Q[{}] = {}", names(Var::State(cj.q)), display(arena, p.generalized[j], names)));
    }
    for (j, cj) in lag.coords.iter().enumerate() {
        notes.push(format!("f[{}] = {}", names(Var::State(cj.q)), display(arena, p.f[j], names)));
    }
    let mut equations = Vec::new();
    for (j, cj) in lag.coords.iter().enumerate() {
        let wj = arena.var(Var::State(cj.w));
        equations.push((cj.q, wj, cj.origin.clone()));
        equations.push((cj.w, acc[j], cj.origin.clone()));
    }
    let info = crate::ir::LagrangeInfo {
        coords: lag.coords.iter().map(|c| (c.q, c.w)).collect(),
        kinetic: arena.add_all(lag.kinetic.iter().copied()),
        potential: arena.add_all(lag.potential.iter().copied()),
        dissipation: arena.add_all(lag.dissipation.iter().copied()),
        mass: p.mass.clone(),
        generalized: p.generalized.clone(),
        f: p.f.clone(),
    };
    Ok(Derived { info, equations, notes, mass: p.mass, forces: p.f })
}
