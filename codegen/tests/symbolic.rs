//! Tests of the symbolic core: the simplifying constructors preserve values, derivatives match
//! finite differences, hash-consing and canonical order, display, tables, tapes and float literals.
//!
//! The property tests generate random expression trees (the plain enum `T` below), evaluate them
//! directly in `f64` as the reference, build them through the `Arena` constructors and compare.
//! Rewriting changes rounding, so the reference is also evaluated several times with every
//! intermediate result perturbed by about 1e-12 relative: the spread of those runs measures how
//! sensitive the expression is at that point. Where it is ill-conditioned (near a jump, a pole or
//! a branch of a comparison) the case is skipped; elsewhere the simplified value must agree within
//! the spread plus 1e-9 relative.

use codegen::diff::{diff, gradient, Differentiator};
use codegen::display::{default_var_name, display, display_mut};
use codegen::expr::{eval, float_literal_tokens, Arena, CmpOp, ExprId, Func, Index, Node, Var};
use codegen::table::{eval_table, pchip_slopes, Interp, TableData};
use codegen::tape::Tape;
use proptest::prelude::*;

const VARS: [Var; 3] = [Var::State(0), Var::State(1), Var::State(2)];

/// A plain expression tree: the reference the arena is compared against.
#[derive(Clone, Debug)]
enum T {
    C(f64),
    V(usize),
    Add(Box<T>, Box<T>),
    Sub(Box<T>, Box<T>),
    Mul(Box<T>, Box<T>),
    Div(Box<T>, Box<T>),
    Neg(Box<T>),
    Pow(Box<T>, Box<T>),
    PowI(Box<T>, i32),
    F1(Func, Box<T>),
    Atan2(Box<T>, Box<T>),
    MinMax(Func, Vec<T>),
    /// Table 0 (pchip) or 1 (linear), derivative order, argument.
    Table(u32, u8, Box<T>),
    Cmp(CmpOp, Box<T>, Box<T>),
    And(Box<T>, Box<T>),
    Or(Box<T>, Box<T>),
    Not(Box<T>),
    Select(Box<T>, Box<T>, Box<T>),
}

fn tables() -> Vec<TableData> {
    vec![
        TableData::new(vec![-2.0, -1.0, 0.0, 0.5, 2.0], vec![1.0, 0.5, 0.7, 2.0, 1.5], Interp::Pchip)
            .unwrap(),
        TableData::new(vec![-1.0, 0.0, 1.5], vec![0.0, 2.0, 1.0], Interp::Linear).unwrap(),
    ]
}

/// The reference evaluator, optionally perturbing every non-boolean intermediate result.
struct Ref<'a> {
    vals: [f64; 3],
    tables: &'a [TableData],
    rng: u64,
    max_abs: f64,
    nonfinite: bool,
    /// Set where the value depends on the sign of a zero, or a derivative is infinite.
    fragile: bool,
}

impl<'a> Ref<'a> {
    fn new(vals: [f64; 3], tables: &'a [TableData], seed: u64) -> Self {
        Ref { vals, tables, rng: seed, max_abs: 0.0, nonfinite: false, fragile: false }
    }

    fn noise(&mut self) -> f64 {
        if self.rng == 0 {
            return 0.0;
        }
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        ((self.rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * 1e-12
    }

    fn ev(&mut self, t: &T) -> f64 {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        let (v, perturb) = match t {
            T::C(c) => (*c, false),
            T::V(i) => (self.vals[*i], false),
            T::Add(x, y) => (self.ev(x) + self.ev(y), true),
            T::Sub(x, y) => (self.ev(x) - self.ev(y), true),
            T::Mul(x, y) => (self.ev(x) * self.ev(y), true),
            T::Div(x, y) => (self.ev(x) / self.ev(y), true),
            T::Neg(x) => (-self.ev(x), false),
            T::Pow(x, y) => {
                let (x, y) = (self.ev(x), self.ev(y));
                self.fragile |= x == 0.0;
                (x.powf(y), true)
            }
            T::PowI(x, k) => (self.ev(x).powi(*k), true),
            T::F1(f, x) => {
                let x = self.ev(x);
                // Points where the derivative is infinite: the chain rule gives inf*0 there even
                // where the composite is locally constant.
                self.fragile |= match f {
                    Func::Asin | Func::Acos => x.abs() >= 1.0,
                    Func::Sqrt => x == 0.0,
                    _ => false,
                };
                let v = match f {
                    Func::Sin => x.sin(),
                    Func::Cos => x.cos(),
                    Func::Tan => x.tan(),
                    Func::Asin => x.asin(),
                    Func::Acos => x.acos(),
                    Func::Atan => x.atan(),
                    Func::Sinh => x.sinh(),
                    Func::Cosh => x.cosh(),
                    Func::Tanh => x.tanh(),
                    Func::Exp => x.exp(),
                    Func::Ln => x.ln(),
                    Func::Log10 => x.log10(),
                    Func::Sqrt => x.sqrt(),
                    Func::Abs => x.abs(),
                    Func::Sign => {
                        if x > 0.0 {
                            1.0
                        } else if x < 0.0 {
                            -1.0
                        } else {
                            0.0
                        }
                    }
                    _ => f64::NAN,
                };
                (v, *f != Func::Sign && *f != Func::Abs)
            }
            T::Atan2(y, x) => {
                let (y, x) = (self.ev(y), self.ev(x));
                // On the branch cut the sign of a zero decides, and the arena has no -0.0.
                self.fragile |= y == 0.0 && (x <= 0.0 || x.is_nan());
                (y.atan2(x), true)
            }
            T::MinMax(f, xs) => {
                let vs: Vec<f64> = xs.iter().map(|x| self.ev(x)).collect();
                let v = vs[1..].iter().fold(vs[0], |a, &x| if *f == Func::Min { a.min(x) } else { a.max(x) });
                (v, false)
            }
            T::Table(id, k, x) => {
                let x = self.ev(x);
                (self.tables[*id as usize].eval(*k, x), true)
            }
            T::Cmp(op, x, y) => {
                let (x, y) = (self.ev(x), self.ev(y));
                let r = match op {
                    CmpOp::Lt => x < y,
                    CmpOp::Le => x <= y,
                    CmpOp::Gt => x > y,
                    CmpOp::Ge => x >= y,
                    CmpOp::Eq => x == y,
                    CmpOp::Ne => x != y,
                };
                (b(r), false)
            }
            T::And(x, y) => {
                let (x, y) = (self.ev(x), self.ev(y));
                (b(x != 0.0 && y != 0.0), false)
            }
            T::Or(x, y) => {
                let (x, y) = (self.ev(x), self.ev(y));
                (b(x != 0.0 || y != 0.0), false)
            }
            T::Not(x) => {
                let x = self.ev(x);
                (b(x == 0.0), false)
            }
            T::Select(c, x, y) => {
                let (c, x, y) = (self.ev(c), self.ev(x), self.ev(y));
                (if c != 0.0 { x } else { y }, false)
            }
        };
        let v = if perturb { v * (1.0 + self.noise()) } else { v };
        if v.is_finite() {
            self.max_abs = self.max_abs.max(v.abs());
        } else {
            self.nonfinite = true;
        }
        v
    }
}

fn build(a: &mut Arena, t: &T) -> ExprId {
    match t {
        T::C(c) => a.constant(*c),
        T::V(i) => a.var(VARS[*i]),
        T::Add(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.add(x, y)
        }
        T::Sub(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.sub(x, y)
        }
        T::Mul(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.mul(x, y)
        }
        T::Div(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.div(x, y)
        }
        T::Neg(x) => {
            let x = build(a, x);
            a.neg(x)
        }
        T::Pow(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.pow(x, y)
        }
        T::PowI(x, k) => {
            let x = build(a, x);
            a.powi(x, *k as i64)
        }
        T::F1(f, x) => {
            let x = build(a, x);
            a.func(*f, vec![x])
        }
        T::Atan2(y, x) => {
            let (y, x) = (build(a, y), build(a, x));
            a.func(Func::Atan2, vec![y, x])
        }
        T::MinMax(f, xs) => {
            let xs: Vec<ExprId> = xs.iter().map(|x| build(a, x)).collect();
            a.func(*f, xs)
        }
        T::Table(id, k, x) => {
            let x = build(a, x);
            a.table(*id, *k, x)
        }
        T::Cmp(op, x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.cmp(*op, x, y)
        }
        T::And(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.and(x, y)
        }
        T::Or(x, y) => {
            let (x, y) = (build(a, x), build(a, y));
            a.or(x, y)
        }
        T::Not(x) => {
            let x = build(a, x);
            a.not(x)
        }
        T::Select(c, x, y) => {
            let (c, x, y) = (build(a, c), build(a, x), build(a, y));
            a.select(c, x, y)
        }
    }
}

fn leaf() -> impl Strategy<Value = T> {
    prop_oneof![
        3 => (0usize..3).prop_map(T::V),
        2 => prop::sample::select(vec![0.0, 1.0, 2.0, -1.0, 0.5, -3.0, 1.5, 0.25, 10.0, -0.1]).prop_map(T::C),
    ]
}

const UNARY: [Func; 15] = [
    Func::Sin,
    Func::Cos,
    Func::Tan,
    Func::Asin,
    Func::Acos,
    Func::Atan,
    Func::Sinh,
    Func::Cosh,
    Func::Tanh,
    Func::Exp,
    Func::Ln,
    Func::Log10,
    Func::Sqrt,
    Func::Abs,
    Func::Sign,
];

const CMPS: [CmpOp; 6] = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];

/// Any expression, including discontinuous and logical ones.
fn any_tree() -> impl Strategy<Value = T> {
    leaf().prop_recursive(5, 40, 3, |inner| {
        let b = |t: T| Box::new(t);
        prop_oneof![
            4 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Add(b(x), b(y))),
            3 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Sub(b(x), b(y))),
            4 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Mul(b(x), b(y))),
            2 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Div(b(x), b(y))),
            2 => inner.clone().prop_map(move |x| T::Neg(b(x))),
            1 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Pow(b(x), b(y))),
            2 => (inner.clone(), -3i32..=4).prop_map(move |(x, k)| T::PowI(b(x), k)),
            3 => (prop::sample::select(UNARY.to_vec()), inner.clone()).prop_map(move |(f, x)| T::F1(f, b(x))),
            1 => (inner.clone(), inner.clone()).prop_map(move |(y, x)| T::Atan2(b(y), b(x))),
            1 => (prop::sample::select(vec![Func::Min, Func::Max]), prop::collection::vec(inner.clone(), 1..4))
                .prop_map(|(f, xs)| T::MinMax(f, xs)),
            1 => (0u32..2, 0u8..4, inner.clone()).prop_map(move |(id, k, x)| T::Table(id, k, b(x))),
            1 => (prop::sample::select(CMPS.to_vec()), inner.clone(), inner.clone())
                .prop_map(move |(op, x, y)| T::Cmp(op, b(x), b(y))),
            1 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::And(b(x), b(y))),
            1 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Or(b(x), b(y))),
            1 => inner.clone().prop_map(move |x| T::Not(b(x))),
            1 => (inner.clone(), inner.clone(), inner.clone()).prop_map(move |(c, x, y)| T::Select(b(c), b(x), b(y))),
        ]
    })
}

/// Expressions that are smooth almost everywhere (kinks and jumps only on thin sets).
fn smooth_tree() -> impl Strategy<Value = T> {
    leaf().prop_recursive(5, 32, 3, |inner| {
        let b = |t: T| Box::new(t);
        let funcs = vec![Func::Sin, Func::Cos, Func::Exp, Func::Atan, Func::Tanh, Func::Sqrt, Func::Ln, Func::Sinh, Func::Abs, Func::Asin, Func::Tan, Func::Log10, Func::Cosh, Func::Acos];
        prop_oneof![
            4 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Add(b(x), b(y))),
            3 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Sub(b(x), b(y))),
            4 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Mul(b(x), b(y))),
            2 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Div(b(x), b(y))),
            1 => inner.clone().prop_map(move |x| T::Neg(b(x))),
            // A symbolic exponent over a positive base: for a negative base the ln(u) term of the
            // derivative is NaN even where the exponent is locally constant.
            1 => (inner.clone(), inner.clone()).prop_map(move |(x, y)| T::Pow(b(T::F1(Func::Exp, b(x))), b(y))),
            2 => (inner.clone(), -3i32..=4).prop_map(move |(x, k)| T::PowI(b(x), k)),
            4 => (prop::sample::select(funcs), inner.clone()).prop_map(move |(f, x)| T::F1(f, b(x))),
            1 => (inner.clone(), inner.clone()).prop_map(move |(y, x)| T::Atan2(b(y), b(x))),
            1 => (prop::sample::select(vec![Func::Min, Func::Max]), prop::collection::vec(inner.clone(), 1..4))
                .prop_map(|(f, xs)| T::MinMax(f, xs)),
            1 => (0u32..2, 0u8..2, inner.clone()).prop_map(move |(id, k, x)| T::Table(id, k, b(x))),
            1 => (prop::sample::select(CMPS[..4].to_vec()), inner.clone(), inner.clone(), inner.clone(), inner.clone())
                .prop_map(move |(op, x, y, p, q)| T::Select(b(T::Cmp(op, b(x), b(y))), b(p), b(q))),
        ]
    })
}

fn var_values(vals: [f64; 3]) -> impl FnMut(Var) -> f64 {
    move |v| VARS.iter().position(|&w| w == v).map(|i| vals[i]).unwrap_or(f64::NAN)
}

/// The reference value at `vals`, or `None` where it or an intermediate is non-finite or huge.
fn reference(t: &T, vals: [f64; 3], tables: &[TableData]) -> Option<f64> {
    let mut r = Ref::new(vals, tables, 0);
    let v = r.ev(t);
    (!r.nonfinite && !r.fragile && r.max_abs <= 1e6).then_some(v)
}

fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

// Every case a property skips (an ill-conditioned point, a non-smooth one, one near a table knot) is
// a proptest rejection (`prop_assume!`), so each property checks exactly CASES accepted cases, and a
// property whose generator mostly produces cases it skips fails instead of passing on a few.
// Measured: every property rejects fewer than 40 cases per 256 accepted, the two that reject most
// (simplification and differentiation, ill-conditioned and non-smooth points) more than 8 (a run
// with a limit of 8 fails for those two, one of 40 passes), about 3-14 %. MAX_REJECTS = 64 allows
// 25 %: far above the measured rate's spread over seeds (binomial, about 22 +- 5), and it fails a
// generator that drifts into producing mostly skipped cases.
const CASES: u32 = 256;
const MAX_REJECTS: u32 = 64;

proptest! {
    #![proptest_config(ProptestConfig {
        cases: CASES,
        max_global_rejects: MAX_REJECTS,
        max_local_rejects: MAX_REJECTS,
        ..ProptestConfig::default()
    })]

    #[test]
    fn simplification_preserves_values(t in any_tree(), x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
        let tables = tables();
        let vals = [x, y, z];
        let want = reference(&t, vals, &tables);
        prop_assume!(want.is_some(), "no finite reference");
        let want = want.unwrap();
        let mut spread = 0.0f64;
        for seed in 1..=4u64 {
            let mut r = Ref::new(vals, &tables, seed.wrapping_mul(0x9e37_79b9_7f4a_7c15));
            let v = r.ev(&t);
            prop_assume!(v.is_finite(), "a perturbed reference is not finite");
            spread = spread.max((v - want).abs());
        }
        let scale = 1.0 + want.abs();
        prop_assume!(spread <= 1e-6 * scale, "ill-conditioned at this point");
        let mut arena = Arena::new();
        let e = build(&mut arena, &t);
        let got = eval(&arena, e, &mut var_values(vals), &tables);
        prop_assert!(
            (got - want).abs() <= 1e-9 * scale + spread,
            "reference {} but arena {} (spread {:e}) for {}",
            want, got, spread, display(&arena, e, &default_var_name)
        );
        let tape = Tape::new(&arena, &[e]);
        let mut out = [0.0];
        tape.eval(&mut var_values(vals), &tables, &mut Vec::new(), &mut out);
        prop_assert!(same_bits(out[0], got), "tape {} but eval {}", out[0], got);
    }

    #[test]
    fn tape_matches_eval_everywhere(t in any_tree(), x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
        // Bit-for-bit, including NaN and infinite results.
        let tables = tables();
        let mut arena = Arena::new();
        let e = build(&mut arena, &t);
        let d = diff(&mut arena, e, VARS[0]);
        let want = [eval(&arena, e, &mut var_values([x, y, z]), &tables), eval(&arena, d, &mut var_values([x, y, z]), &tables)];
        let tape = Tape::new(&arena, &[e, d]);
        let mut out = [0.0; 2];
        let mut scratch = vec![7.0; 3];
        tape.eval(&mut var_values([x, y, z]), &tables, &mut scratch, &mut out);
        prop_assert!(same_bits(out[0], want[0]) && same_bits(out[1], want[1]));
        let values: Vec<f64> = tape.vars().iter().map(|&v| var_values([x, y, z])(v)).collect();
        let mut out2 = [0.0; 2];
        tape.eval_vars(&values, &tables, &mut scratch, &mut out2);
        prop_assert!(same_bits(out2[0], want[0]) && same_bits(out2[1], want[1]));
    }

    #[test]
    fn diff_matches_finite_differences(t in smooth_tree(), x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
        let tables = tables();
        prop_assume!(reference(&t, [x, y, z], &tables).is_some(), "no finite reference");
        let mut arena = Arena::new();
        let e = build(&mut arena, &t);
        // The differences are taken of the built (simplified) expression, the one `diff` derives:
        // a rewrite that is exact in the reals may round differently from the reference tree, and
        // at a comparison's tie (`z <= z` after `-1/(-1/z)` became `z`) pick the other branch of a
        // `Select`, which the reference's differences would then hold against the derivative.
        // simplification_preserves_values compares the two expressions' values.
        let f = |x: f64| Some(eval(&arena, e, &mut var_values([x, y, z]), &tables)).filter(|v| v.is_finite());
        // Central differences with one Richardson step, at two step sizes: where they disagree the
        // function is not smooth enough around x, and the case is skipped.
        let central = |h: f64| -> Option<f64> { Some((f(x + h)? - f(x - h)?) / (2.0 * h)) };
        let richardson = |h: f64| -> Option<f64> { Some((4.0 * central(h / 2.0)? - central(h)?) / 3.0) };
        let (r1, r2) = (richardson(1e-3), richardson(2.5e-4));
        prop_assume!(r1.is_some() && r2.is_some(), "no finite differences");
        let (r1, r2) = (r1.unwrap(), r2.unwrap());
        prop_assume!((r1 - r2).abs() <= 1e-6 * (1.0 + r2.abs()) && r2.abs() <= 1e6, "not smooth around x");
        let d = diff(&mut arena, e, VARS[0]);
        let got = eval(&arena, d, &mut var_values([x, y, z]), &tables);
        prop_assert!(
            (got - r2).abs() <= 1e-5 * (1.0 + r2.abs()),
            "finite difference {} but derivative {} = {} of {}",
            r2, got, display(&arena, d, &default_var_name), display(&arena, e, &default_var_name)
        );
        // A variable the expression does not mention has derivative exactly 0.
        let dt = diff(&mut arena, e, Var::Time);
        prop_assert_eq!(arena.as_const(dt), Some(0.0));
    }

    #[test]
    fn construction_order_does_not_matter(t in any_tree()) {
        // Building the same tree in an arena that already holds other nodes gives the same text.
        let mut a1 = Arena::new();
        let e1 = build(&mut a1, &t);
        let mut a2 = Arena::new();
        for i in (0..3).rev() {
            let v = a2.var(VARS[i]);
            let s = a2.sin(v);
            let c = a2.constant(i as f64 + 0.5);
            a2.mul(s, c);
        }
        let e2 = build(&mut a2, &t);
        prop_assert_eq!(display(&a1, e1, &default_var_name), display(&a2, e2, &default_var_name));
    }

    #[test]
    fn pchip_is_monotone_between_monotone_knots(
        steps in prop::collection::vec((0.05f64..3.0, 0.0f64..2.0), 2..8),
        decreasing in any::<bool>(),
    ) {
        let mut xs = vec![0.0];
        let mut ys = vec![1.0];
        for (dx, dy) in &steps {
            xs.push(xs.last().unwrap() + dx);
            ys.push(ys.last().unwrap() + if decreasing { -dy } else { *dy });
        }
        let t = TableData::new(xs.clone(), ys.clone(), Interp::Pchip).unwrap();
        for k in 0..xs.len() {
            prop_assert!((t.eval(0, xs[k]) - ys[k]).abs() <= 1e-12 * (1.0 + ys[k].abs()));
        }
        for k in 0..xs.len() - 1 {
            let (lo, hi) = (ys[k].min(ys[k + 1]), ys[k].max(ys[k + 1]));
            let mut prev = t.eval(0, xs[k]);
            for j in 1..=50 {
                let x = xs[k] + (xs[k + 1] - xs[k]) * j as f64 / 50.0;
                let v = t.eval(0, x);
                let tol = 1e-12 * (1.0 + v.abs());
                prop_assert!(v >= lo - tol && v <= hi + tol, "overshoot at {}: {} outside [{}, {}]", x, v, lo, hi);
                if decreasing {
                    prop_assert!(v <= prev + tol);
                } else {
                    prop_assert!(v >= prev - tol);
                }
                prev = v;
            }
        }
    }

    #[test]
    fn table_derivatives_match_finite_differences(x in -3.0f64..3.0, pchip in any::<bool>()) {
        let t = TableData::new(
            vec![-2.0, -1.0, 0.0, 0.5, 2.0],
            vec![1.0, 0.5, 0.7, 2.0, 1.5],
            if pchip { Interp::Pchip } else { Interp::Linear },
        ).unwrap();
        let h = 1e-6;
        // Stay away from the knots, where higher derivatives jump.
        prop_assume!(t.xs.iter().all(|k| (x - k).abs() >= 1e-4), "near a knot");
        for order in 0..3u8 {
            let fd = (t.eval(order, x + h) - t.eval(order, x - h)) / (2.0 * h);
            let d = t.eval(order + 1, x);
            prop_assert!((fd - d).abs() <= 1e-5 * (1.0 + d.abs()), "order {}: fd {} vs {}", order + 1, fd, d);
        }
        prop_assert_eq!(t.eval(4, x), 0.0);
    }
}

// -------------------------------------------------------------------------------------------------
// Hash-consing and simplification rules.

/// The constant value of a freshly built expression.
fn konst(a: &mut Arena, f: impl FnOnce(&mut Arena) -> ExprId) -> Option<f64> {
    let e = f(a);
    a.as_const(e)
}

fn xyz(a: &mut Arena) -> (ExprId, ExprId, ExprId) {
    (a.var(VARS[0]), a.var(VARS[1]), a.var(VARS[2]))
}

fn show(a: &Arena, e: ExprId) -> String {
    display(a, e, &|v: Var| match v {
        Var::State(0) => "x".into(),
        Var::State(1) => "y".into(),
        Var::State(2) => "z".into(),
        other => default_var_name(other),
    })
}

#[test]
fn hash_consing() {
    let mut a = Arena::new();
    let (x, y, z) = xyz(&mut a);
    assert_eq!(a.add(x, y), a.add(y, x));
    assert_eq!(a.mul(x, y), a.mul(y, x));
    let xy = a.add(x, y);
    let yz = a.add(y, z);
    assert_eq!(a.add(xy, z), a.add(x, yz));
    assert_eq!(a.sin(x), a.sin(x));
    assert_eq!(a.var(VARS[0]), x);
    assert_eq!(a.constant(-0.0), a.constant(0.0));
    assert_eq!(a.constant(f64::NAN), a.constant(-f64::NAN));
    assert_eq!(konst(&mut a, |a| a.constant(-0.0)).map(f64::to_bits), Some(0.0f64.to_bits()));
    let n = a.len();
    let again = a.add(y, x);
    assert_eq!(again, xy);
    assert_eq!(a.len(), n, "rebuilding an existing expression adds no node");
    let e1 = a.cmp(CmpOp::Eq, x, y);
    let e2 = a.cmp(CmpOp::Eq, y, x);
    assert_eq!(e1, e2);
    let c1 = a.and(e1, x);
    let c2 = a.and(x, e1);
    assert_eq!(c1, c2);
}

#[test]
fn like_terms_and_powers() {
    let mut a = Arena::new();
    let (x, y, _) = xyz(&mut a);
    let two = a.constant(2.0);
    let three = a.constant(3.0);
    let xx = a.add(x, x);
    assert_eq!(a.node(xx), &Node::Mul(vec![two, x]));
    let t2 = a.mul(two, x);
    let t3 = a.mul(three, x);
    let five_x = a.add(t2, t3);
    assert_eq!(show(&a, five_x), "5*x");
    assert_eq!(a.mul(x, x), a.powi(x, 2));
    let p2 = a.powi(x, 2);
    let p3 = a.powi(x, 3);
    assert_eq!(a.mul(p2, p3), a.powi(x, 5));
    let half = a.constant(0.5);
    let sx = a.pow(x, half);
    assert_eq!(a.mul(sx, sx), x);
    let zero = a.constant(0.0);
    let one = a.constant(1.0);
    assert_eq!(a.sub(x, x), zero);
    assert_eq!(a.mul(x, zero), zero);
    assert_eq!(a.add(x, zero), x);
    assert_eq!(a.mul(x, one), x);
    assert_eq!(a.pow(x, zero), one);
    assert_eq!(a.pow(x, one), x);
    assert_eq!(a.div(x, x), one);
    let nx = a.neg(x);
    assert_eq!(a.neg(nx), x);
    let minus_one = a.constant(-1.0);
    assert_eq!(a.node(nx), &Node::Mul(vec![minus_one, x]));
    // 2*(x + y) - 2*x = 2*y: the numeric factor is distributed over the sum.
    let s = a.add(x, y);
    let ts = a.mul(two, s);
    let r = a.sub(ts, t2);
    assert_eq!(r, a.mul(two, y));
    // (x + y) - (y + x) = 0 and (x*y)/(y*x) = 1.
    let s2 = a.add(y, x);
    assert_eq!(a.sub(s, s2), zero);
    let p = a.mul(x, y);
    let q = a.mul(y, x);
    assert_eq!(a.div(p, q), one);
    // (x*y)^2 = x^2*y^2 and (x^2)^3 = x^6; (x^2)^0.5 stays (it is |x|, not x).
    let pp = a.powi(p, 2);
    let y2 = a.powi(y, 2);
    assert_eq!(pp, a.mul(p2, y2));
    assert_eq!(a.powi(p2, 3), a.powi(x, 6));
    let root = a.pow(p2, half);
    assert!(matches!(a.node(root), Node::Pow(..)));
    // Constants fold.
    let c = a.add(two, three);
    assert_eq!(a.as_const(c), Some(5.0));
    let c = a.div(one, two);
    assert_eq!(a.as_const(c), Some(0.5));
    let c = a.pow(two, three);
    assert_eq!(a.as_const(c), Some(8.0));
}

#[test]
fn signs_functions_and_logic() {
    let mut a = Arena::new();
    let (x, y, _) = xyz(&mut a);
    let m3 = a.constant(-3.0);
    assert_eq!(konst(&mut a, |a| a.func(Func::Sign, vec![m3])), Some(-1.0));
    assert_eq!(konst(&mut a, |a| a.func(Func::Abs, vec![m3])), Some(3.0));
    let z0 = a.constant(0.0);
    assert_eq!(konst(&mut a, |a| a.sign(z0)), Some(0.0));
    // Odd and even functions of a negated argument.
    let xmy = a.sub(x, y);
    let ymx = a.sub(y, x);
    assert_eq!(a.cos(xmy), a.cos(ymx));
    let s1 = a.sin(xmy);
    let s2 = a.sin(ymx);
    assert_eq!(a.add(s1, s2), z0);
    assert_eq!(a.abs(xmy), a.abs(ymx));
    let sq1 = a.powi(xmy, 2);
    let sq2 = a.powi(ymx, 2);
    assert_eq!(sq1, sq2);
    let ax = a.abs(x);
    assert_eq!(a.abs(ax), ax);
    // min and max.
    let one = a.constant(1.0);
    let two = a.constant(2.0);
    let m = a.func(Func::Min, vec![x, two, one, x]);
    assert_eq!(m, a.min(one, x));
    let inner = a.max(x, y);
    assert_eq!(a.func(Func::Max, vec![inner, y, x]), inner);
    assert_eq!(konst(&mut a, |a| a.func(Func::Max, vec![one, two])), Some(2.0));
    assert_eq!(a.func(Func::Min, vec![x]), x);
    assert!(konst(&mut a, |a| a.func(Func::Min, vec![])).is_some_and(f64::is_nan));
    assert!(konst(&mut a, |a| a.func(Func::Sin, vec![x, y])).is_some_and(f64::is_nan));
    // Comparisons and logic.
    let lt = a.cmp(CmpOp::Lt, x, y);
    assert_eq!(konst(&mut a, |a| a.cmp(CmpOp::Lt, x, x)), Some(0.0));
    assert_eq!(konst(&mut a, |a| a.cmp(CmpOp::Le, x, x)), Some(1.0));
    assert_eq!(a.not(lt), a.cmp(CmpOp::Ge, x, y));
    let nlt = a.not(lt);
    assert_eq!(a.not(nlt), lt);
    assert_eq!(a.and(lt, one), lt);
    assert_eq!(a.and(lt, z0), z0);
    assert_eq!(a.or(lt, one), one);
    assert_eq!(a.or(z0, lt), lt);
    assert_eq!(a.and(x, one), a.cmp(CmpOp::Ne, x, z0));
    // select.
    assert_eq!(a.select(one, x, y), x);
    assert_eq!(a.select(z0, x, y), y);
    assert_eq!(a.select(lt, x, x), x);
    let nx = a.not(x);
    assert_eq!(a.select(nx, x, y), a.select(x, y, x));
    let inner = a.select(lt, x, y);
    assert_eq!(a.select(lt, inner, two), a.select(lt, x, two));
    // Tables: derivative orders above 3 vanish.
    assert_eq!(a.table(0, 4, x), z0);
}

#[test]
fn canonical_order_is_independent_of_construction_order() {
    let build1 = |a: &mut Arena| {
        let (x, y, z) = xyz(a);
        let yz = a.mul(y, z);
        let s = a.sin(x);
        let t = a.add_all([x, yz, s]);
        let c = a.constant(3.0);
        a.mul(t, c)
    };
    let build2 = |a: &mut Arena| {
        let z = a.var(VARS[2]);
        let c = a.constant(3.0);
        let x = a.var(VARS[0]);
        let s = a.sin(x);
        let y = a.var(VARS[1]);
        let zy = a.mul(z, y);
        let t = a.add_all([s, zy, x]);
        a.mul(c, t)
    };
    let mut a1 = Arena::new();
    let e1 = build1(&mut a1);
    let mut a2 = Arena::new();
    let e2 = build2(&mut a2);
    assert_eq!(show(&a1, e1), show(&a2, e2));
    assert_eq!(a1.node(e1).children().count(), 3);
}

// -------------------------------------------------------------------------------------------------
// Display.

#[test]
fn display_forms() {
    let mut a = Arena::new();
    let (x, y, z) = xyz(&mut a);
    let e = a.sub(x, y);
    assert_eq!(show(&a, e), "x - y");
    let e = a.sub(y, x);
    assert_eq!(show(&a, e), "y - x");
    let e = a.div(x, y);
    assert_eq!(show(&a, e), "x/y");
    let yz = a.mul(y, z);
    let e = a.div(x, yz);
    assert_eq!(show(&a, e), "x/(y*z)");
    let e = a.powi(y, -2);
    assert_eq!(show(&a, e), "1/y^2");
    let e = a.powi(x, 2);
    assert_eq!(show(&a, e), "x^2");
    let s = a.add(x, y);
    let e = a.powi(s, 2);
    assert_eq!(show(&a, e), "(x + y)^2");
    let e = a.neg(x);
    assert_eq!(show(&a, e), "-x");
    let two = a.constant(2.0);
    let e = a.mul(two, x);
    assert_eq!(show(&a, e), "2*x");
    let one = a.constant(1.0);
    let e = a.sub(x, one);
    assert_eq!(show(&a, e), "x - 1");
    let e = a.sub(one, x);
    assert_eq!(show(&a, e), "1 - x");
    let sx = a.sin(x);
    let e = a.atan2(sx, y);
    assert_eq!(show(&a, e), "atan2(sin(x), y)");
    let half = a.constant(0.5);
    let e = a.pow(x, half);
    assert_eq!(show(&a, e), "x^0.5");
    let mh = a.constant(-0.5);
    let e = a.pow(x, mh);
    assert_eq!(show(&a, e), "x^(-0.5)");
    let e = a.pow(x, y);
    assert_eq!(show(&a, e), "x^y");
    let lt = a.cmp(CmpOp::Lt, x, y);
    let gt = a.cmp(CmpOp::Gt, y, z);
    let e = a.and(lt, gt);
    let text = show(&a, e);
    assert!(text == "x < y and y > z" || text == "y > z and x < y", "{text}");
    let e = a.select(lt, x, y);
    assert_eq!(show(&a, e), "if x < y { x } else { y }");
    let inner = a.select(gt, y, z);
    let e = a.select(lt, x, inner);
    assert_eq!(show(&a, e), "if x < y { x } else if y > z { y } else { z }");
    let e = a.not(x);
    assert_eq!(show(&a, e), "not x");
    let e = a.add(sx, lt);
    assert!(show(&a, e).contains("(x < y)"));
    let tiny = a.constant(1e-300);
    assert_eq!(show(&a, tiny), "1e-300");
    let tenth = a.constant(0.1);
    let e = a.mul(tenth, x);
    assert_eq!(show(&a, e), "0.1*x");
    let t = a.table(2, 1, x);
    assert_eq!(show(&a, t), "table2'(x)");
    let e = a.var(Var::StateElem(3, Index::Loop(-1)));
    assert_eq!(show(&a, e), "x3[i-1]");
    let e = a.var(Var::ParamElem(1, Index::End(0)));
    assert_eq!(show(&a, e), "p1[n]");
    // A product with a negative coefficient inside a sum is a subtraction.
    let m2 = a.constant(-2.0);
    let t = a.mul_all([m2, x, y]);
    let e = a.add(z, t);
    assert_eq!(show(&a, e), "z - 2*x*y");
    // A stateful naming function works too.
    let mut calls = 0;
    let text = display_mut(&a, e, &mut |v| {
        calls += 1;
        format!("{v:?}")
    });
    assert!(text.contains("State(0)"));
    assert_eq!(calls, 3);
}

// -------------------------------------------------------------------------------------------------
// Traversals, substitution, differentiation.

#[test]
fn topo_order_and_use_counts() {
    let mut a = Arena::new();
    let (x, y, _) = xyz(&mut a);
    let s = a.sin(x);
    let p = a.mul(s, y);
    let e = a.add(p, s);
    let order = a.topo_order(&[e, s]);
    let pos = |n: ExprId| order.iter().position(|&m| m == n).unwrap();
    for &n in &order {
        for c in a.node(n).children() {
            assert!(pos(c) < pos(n), "child after parent");
        }
    }
    assert_eq!(order.len(), 5);
    assert_eq!(order, a.topo_order(&[e, s]), "deterministic");
    let counts = a.use_counts(&[e, s]);
    assert_eq!(counts[&s], 3, "used by the product, the sum and once as a root");
    assert_eq!(counts[&e], 1);
    assert_eq!(counts[&x], 1);
    assert_eq!(a.free_vars(e).into_iter().collect::<Vec<_>>(), vec![VARS[0], VARS[1]]);
}

#[test]
fn substitute_rebuilds_and_simplifies() {
    let mut a = Arena::new();
    let (x, y, _) = xyz(&mut a);
    let s = a.sin(x);
    let e = a.mul(s, y);
    let e = a.add(e, x);
    let one = a.constant(1.0);
    let yp1 = a.add(y, one);
    let mut calls = 0;
    let r = a.substitute(e, &mut |_, v| {
        calls += 1;
        (v == VARS[0]).then_some(yp1)
    });
    assert_eq!(calls, 2);
    let want = {
        let s = a.sin(yp1);
        let m = a.mul(s, y);
        a.add(m, yp1)
    };
    assert_eq!(r, want);
    // Substituting x by x - x collapses to the y-free part.
    let zero = a.constant(0.0);
    let r = a.substitute(e, &mut |_, v| (v == VARS[0]).then_some(zero));
    assert_eq!(r, zero);
}

/// A DAG whose tree is exponentially large: e_{k+1} = sin(e_k)*e_k + e_k.
fn deep_dag(a: &mut Arena, levels: usize) -> ExprId {
    let mut e = a.var(VARS[0]);
    for _ in 0..levels {
        let s = a.sin(e);
        let p = a.mul(s, e);
        e = a.add(p, e);
    }
    e
}

#[test]
fn diff_and_substitute_are_linear_on_dags() {
    let mut a = Arena::new();
    let e = deep_dag(&mut a, 300);
    let before = a.len();
    let d = diff(&mut a, e, VARS[0]);
    assert!(a.len() - before < 40 * 300, "derivative grew the arena by {}", a.len() - before);
    let y = a.var(VARS[1]);
    let r = a.substitute(e, &mut |_, v| (v == VARS[0]).then_some(y));
    assert!(a.dag_size(&[r]) <= a.dag_size(&[e]) + 1);
    // Shallow version, checked numerically against finite differences.
    let mut b = Arena::new();
    let e = deep_dag(&mut b, 3);
    let d3 = diff(&mut b, e, VARS[0]);
    let f = |x: f64| eval(&b, e, &mut var_values([x, 0.0, 0.0]), &[]);
    let h = 1e-6;
    let fd = (f(0.3 + h) - f(0.3 - h)) / (2.0 * h);
    let got = eval(&b, d3, &mut var_values([0.3, 0.0, 0.0]), &[]);
    assert!((fd - got).abs() < 1e-6 * (1.0 + got.abs()), "{fd} vs {got}");
    let _ = d;
}

#[test]
fn differentiator_reuses_its_memo() {
    let mut a = Arena::new();
    let (x, y, z) = xyz(&mut a);
    let xy = a.mul(x, y);
    let s = a.sin(xy);
    let e1 = a.add(s, z);
    let e2 = a.mul(s, z);
    let mut d = Differentiator::default();
    let d1x = d.diff(&mut a, e1, VARS[0]);
    let d1y = d.diff(&mut a, e1, VARS[1]);
    let n = a.len();
    let d2x = d.diff(&mut a, e2, VARS[0]);
    assert_eq!(d1x, diff(&mut a, e1, VARS[0]));
    assert_eq!(d1y, diff(&mut a, e1, VARS[1]));
    assert_eq!(d2x, diff(&mut a, e2, VARS[0]));
    assert!(a.len() >= n);
    // d/dx sin(x*y) = y*cos(x*y).
    let c = a.cos(xy);
    assert_eq!(d1x, a.mul(y, c));
    assert_eq!(gradient(&mut a, e1, &[VARS[0], VARS[1], VARS[2]]), vec![d1x, d1y, a.constant(1.0)]);
}

#[test]
fn derivative_rules() {
    let mut a = Arena::new();
    let (x, y, _) = xyz(&mut a);
    let one = a.constant(1.0);
    let zero = a.constant(0.0);
    assert_eq!(diff(&mut a, x, VARS[0]), one);
    assert_eq!(diff(&mut a, y, VARS[0]), zero);
    // d/dx x^3 = 3 x^2.
    let p3 = a.powi(x, 3);
    let want = {
        let three = a.constant(3.0);
        let x2 = a.powi(x, 2);
        a.mul(three, x2)
    };
    assert_eq!(diff(&mut a, p3, VARS[0]), want);
    // abs' = sign, sign' = 0, comparisons' = 0.
    let ax = a.abs(x);
    assert_eq!(diff(&mut a, ax, VARS[0]), a.sign(x));
    let sx = a.sign(x);
    assert_eq!(diff(&mut a, sx, VARS[0]), zero);
    let lt = a.cmp(CmpOp::Lt, x, y);
    assert_eq!(diff(&mut a, lt, VARS[0]), zero);
    // Select differentiates its branches only.
    let x2 = a.powi(x, 2);
    let sel = a.select(lt, x2, y);
    let two_x = {
        let two = a.constant(2.0);
        a.mul(two, x)
    };
    assert_eq!(diff(&mut a, sel, VARS[0]), a.select(lt, two_x, zero));
    // min(x, y)' = if x <= y { 1 } else { 0 }.
    let m = a.min(x, y);
    let dm = diff(&mut a, m, VARS[0]);
    for (xv, yv, want) in [(0.0, 1.0, 1.0), (2.0, 1.0, 0.0), (1.0, 1.0, 1.0)] {
        assert_eq!(eval(&a, dm, &mut var_values([xv, yv, 0.0]), &[]), want);
    }
    // Tables: T(u)' = T'(u) u'.
    let t = a.table(0, 0, x2);
    let dt = diff(&mut a, t, VARS[0]);
    let t1 = a.table(0, 1, x2);
    assert_eq!(dt, a.mul(t1, two_x));
    // atan2(y, x) partials: -y/(x^2+y^2) and x/(x^2+y^2).
    let at = a.atan2(y, x);
    let dx = diff(&mut a, at, VARS[0]);
    let dy = diff(&mut a, at, VARS[1]);
    let v = |a: &Arena, e, xv: f64, yv: f64| eval(a, e, &mut var_values([xv, yv, 0.0]), &[]);
    assert!((v(&a, dx, 0.6, 0.8) - (-0.8)).abs() < 1e-15);
    assert!((v(&a, dy, 0.6, 0.8) - 0.6).abs() < 1e-15);
    // Symbolic exponent: d/dx 2^x = 2^x ln 2, d/dx x^y = y x^(y-1).
    let two = a.constant(2.0);
    let px = a.pow(two, x);
    let dpx = diff(&mut a, px, VARS[0]);
    assert!((v(&a, dpx, 1.5, 0.0) - 2f64.powf(1.5) * 2f64.ln()).abs() < 1e-14);
    let pxy = a.pow(x, y);
    let dpxy = diff(&mut a, pxy, VARS[0]);
    assert!((v(&a, dpxy, 1.5, 2.5) - 2.5 * 1.5f64.powf(1.5)).abs() < 1e-14);
}

// -------------------------------------------------------------------------------------------------
// Tables.

#[test]
fn pchip_matches_hand_calculation() {
    // Knots x = [0, 1, 3], y = [0, 2, 3]: intervals h = [1, 2], secants m = [2, 0.5].
    //
    // Interior slope (weighted harmonic mean): w1 = 2*h1 + h0 = 5, w2 = h1 + 2*h0 = 4,
    //   1/d1 = (w1/m0 + w2/m1)/(w1 + w2) = (2.5 + 8)/9 = 7/6, so d1 = 6/7.
    // First end: d = ((2*h0 + h1)*m0 - h0*m1)/(h0 + h1) = (4*2 - 0.5)/3 = 2.5; same sign as m0,
    //   and m0, m1 have the same sign, so d0 = 2.5.
    // Last end (h0 = 2, h1 = 1, m0 = 0.5, m1 = 2): d = (5*0.5 - 2*2)/3 = -0.5, whose sign differs
    //   from m0, so d2 = 0.
    // At x = 0.5 (segment 0, t = 0.5, Hermite basis h00 = 0.5, h10 = 0.125, h01 = 0.5,
    //   h11 = -0.125): p = 0.125*1*2.5 + 0.5*2 - 0.125*1*(6/7) = 1.3125 - 0.75/7 = 135/112.
    //   p' = d0 + 2*c2*s + 3*c3*s^2 with c2 = (3*2 - 2*2.5 - 6/7)/1 = 1/7, c3 = (2.5 + 6/7 - 4) = -9/14:
    //   p' = 2.5 + 1/7 - 27/56 = 121/56; p'' = 2*c2 + 6*c3*s = 2/7 - 27/14 = -23/14; p''' = -27/7.
    // At x = 2 (segment 1, t = 0.5, h = 2): p = 0.5*2 + 0.125*2*(6/7) + 0.5*3 + 0 = 2.5 + 3/14 = 19/7.
    // Outside: x = -1 gives 0 + 2.5*(-1) = -2.5 (slope 2.5), x = 4 gives 3 + 0*1 = 3 (slope 0).
    let t = TableData::new(vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 3.0], Interp::Pchip).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * (1.0 + b.abs());
    assert!(close(t.ds[0], 2.5) && close(t.ds[1], 6.0 / 7.0) && t.ds[2] == 0.0, "{:?}", t.ds);
    assert!(close(t.eval(0, 0.5), 135.0 / 112.0), "{}", t.eval(0, 0.5));
    assert!(close(t.eval(1, 0.5), 121.0 / 56.0));
    assert!(close(t.eval(2, 0.5), -23.0 / 14.0));
    assert!(close(t.eval(3, 0.5), -27.0 / 7.0));
    assert!(close(t.eval(0, 2.0), 19.0 / 7.0));
    for (k, (&x, &y)) in t.xs.iter().zip(&t.ys).enumerate() {
        assert!(close(t.eval(0, x), y), "knot {k}");
        assert!(close(t.eval(1, x), t.ds[k]), "slope at knot {k}");
    }
    assert!(close(t.eval(0, -1.0), -2.5));
    assert!(close(t.eval(1, -1.0), 2.5));
    assert_eq!(t.eval(2, -1.0), 0.0);
    assert!(close(t.eval(0, 4.0), 3.0));
    assert_eq!(t.eval(1, 4.0), 0.0);
    assert!(t.eval(0, f64::NAN).is_nan());

    // The end-point limiter: x = [0, 1, 2], y = [0, 1, -9], so m = [1, -10].
    // First end: d = (3*1 - 1*(-10))/2 = 6.5 has the sign of m0, but m0 and m1 differ in sign and
    //   |d| > 3|m0|, so d0 = 3*m0 = 3. Interior: the secants change sign, so d1 = 0.
    // Last end (m0 = -10, m1 = 1): d = (3*(-10) - 1)/2 = -15.5, sign of m0, |d| <= 30: kept.
    assert_eq!(pchip_slopes(&[0.0, 1.0, 2.0], &[0.0, 1.0, -9.0]), vec![3.0, 0.0, -15.5]);
    // Two knots: a straight line.
    assert_eq!(pchip_slopes(&[0.0, 2.0], &[1.0, 2.0]), vec![0.5, 0.5]);
    // Flat secants give zero interior slopes.
    assert_eq!(pchip_slopes(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0, 1.0, 2.0])[1..3], [0.0, 0.0]);
}

#[test]
fn linear_tables() {
    let t = TableData::new(vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 3.0], Interp::Linear).unwrap();
    assert_eq!(t.eval(0, 0.5), 1.0);
    assert_eq!(t.eval(0, 2.0), 2.5);
    assert_eq!(t.eval(1, 0.5), 2.0);
    // At an interior knot the slope is that of the segment to the right; at the last, the left.
    assert_eq!(t.eval(1, 1.0), 0.5);
    assert_eq!(t.eval(1, 3.0), 0.5);
    assert_eq!(t.eval(1, 0.0), 2.0);
    assert_eq!(t.eval(2, 0.5), 0.0);
    // Linear extrapolation with the end slopes.
    assert_eq!(t.eval(0, -1.0), -2.0);
    assert_eq!(t.eval(0, 5.0), 4.0);
    assert_eq!(t.eval(1, -1.0), 2.0);
    assert_eq!(t.ds, vec![2.0, 0.5, 0.5]);
    // The free function over slices gives the same values.
    assert_eq!(eval_table(&t.xs, &t.ys, &t.ds, false, 0, 2.0), 2.5);
    assert!(eval_table(&[], &[], &[], true, 0, 1.0).is_nan());
    assert_eq!(eval_table(&[1.0], &[4.0], &[0.0], true, 0, 7.0), 4.0);
}

#[test]
fn table_validation() {
    assert!(TableData::new(vec![0.0], vec![1.0], Interp::Linear).is_err());
    assert!(TableData::new(vec![0.0, 1.0], vec![1.0], Interp::Linear).is_err());
    assert!(TableData::new(vec![0.0, 0.0], vec![1.0, 2.0], Interp::Pchip).is_err());
    assert!(TableData::new(vec![1.0, 0.0], vec![1.0, 2.0], Interp::Pchip).is_err());
    assert!(TableData::new(vec![0.0, f64::NAN], vec![1.0, 2.0], Interp::Pchip).is_err());
    assert!(TableData::new(vec![0.0, 1.0], vec![1.0, f64::INFINITY], Interp::Pchip).is_err());
    assert!(TableData::new(vec![0.0, 1.0], vec![1.0, 2.0], Interp::Pchip).is_ok());
}

// -------------------------------------------------------------------------------------------------
// Tapes and literals.

#[test]
fn tape_with_several_roots() {
    let mut a = Arena::new();
    let (x, y, z) = xyz(&mut a);
    let s = a.sin(x);
    let e1 = a.mul(s, y);
    let e2 = a.add(s, z);
    let tape = Tape::new(&a, &[e1, e2, x]);
    assert_eq!(tape.len(), a.dag_size(&[e1, e2, x]));
    assert_eq!(tape.n_outputs(), 3);
    let mut out = [0.0; 3];
    let mut scratch = Vec::new();
    tape.eval(&mut var_values([0.5, 2.0, 3.0]), &[], &mut scratch, &mut out);
    assert_eq!(out, [0.5f64.sin() * 2.0, 0.5f64.sin() + 3.0, 0.5]);
    // A missing table evaluates to NaN rather than panicking.
    let t = a.table(9, 0, x);
    let tape = Tape::new(&a, &[t]);
    let mut out = [0.0];
    tape.eval(&mut var_values([0.5, 2.0, 3.0]), &[], &mut scratch, &mut out);
    assert!(out[0].is_nan());
}

fn literal_value(e: &syn::Expr) -> f64 {
    match e {
        syn::Expr::Lit(syn::ExprLit { lit: syn::Lit::Float(f), .. }) => {
            assert_eq!(f.suffix(), "f64");
            f.base10_parse::<f64>().unwrap()
        }
        syn::Expr::Paren(p) => literal_value(&p.expr),
        syn::Expr::Unary(syn::ExprUnary { op: syn::UnOp::Neg(_), expr, .. }) => -literal_value(expr),
        syn::Expr::Path(p) => {
            let text = quote::quote!(#p).to_string().replace(' ', "");
            match text.as_str() {
                "f64::INFINITY" => f64::INFINITY,
                "f64::NEG_INFINITY" => f64::NEG_INFINITY,
                "f64::NAN" => f64::NAN,
                other => panic!("unexpected path {other}"),
            }
        }
        other => panic!("unexpected literal form {}", quote::quote!(#other)),
    }
}

#[test]
fn float_literals_round_trip() {
    let values = [
        0.0,
        -0.0,
        1.0,
        2.0,
        -2.5,
        0.1,
        1e-300,
        5e-324,
        f64::MAX,
        f64::MIN_POSITIVE,
        -f64::MAX,
        1e300,
        1e16,
        123456789.125,
        std::f64::consts::PI,
        -1e-7,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for v in values {
        let tokens = float_literal_tokens(v);
        let text = tokens.to_string();
        let parsed: syn::Expr = syn::parse2(tokens).unwrap_or_else(|e| panic!("{text}: {e}"));
        let back = literal_value(&parsed);
        assert_eq!(back.to_bits(), v.to_bits(), "{v:?} became {text}");
        assert!(text.len() < 40, "{text} is too long");
    }
    assert!(literal_value(&syn::parse2(float_literal_tokens(f64::NAN)).unwrap()).is_nan());
    assert_eq!(float_literal_tokens(1e-300).to_string(), "1e-300f64");
    assert_eq!(float_literal_tokens(2.0).to_string(), "2.0f64");
    // In an expression context a negative literal stays one operand.
    let neg = float_literal_tokens(-2.5);
    let e: syn::Expr = syn::parse2(quote::quote!(x * #neg.powi(2))).unwrap();
    assert!(matches!(e, syn::Expr::Binary(_)));
}
