//! The simplifying constructors of [`Arena`]: every node is built through them.
//!
//! This module owns the local rewrite rules. Each constructor folds constants, applies a few
//! algebraic identities and puts the node in canonical form (see [`crate::expr::Node`]) before
//! hash-consing it, so equal expressions tend to become the same node and derivatives stay small.
//!
//! The rules preserve values for finite operands, up to rounding:
//! - sums are flattened, constants added, like terms collected (`x + x = 2*x`,
//!   `2*x*y + 3*x*y = 5*x*y`), zero terms dropped and a numeric factor distributed over a sum
//!   (`2*(x + y) = 2*x + 2*y`);
//! - products are flattened, constants multiplied, powers of the same base with numeric exponents
//!   merged (`x*x = x^2`, `x^a*x^b = x^(a+b)`), and `x*0 = 0`. This and `x^a*x^-a = 1` assume finite
//!   operands (and `x != 0` for the latter), as every computer algebra system does;
//! - `x^0 = 1`, `x^1 = x`, `1^x = 1`, `(x^a)^n = x^(a*n)` and `(x*y)^n = x^n*y^n` for integer `n`;
//! - negation is `-1*x`, subtraction `a + -1*b`, division `a*b^-1`;
//! - odd functions take the sign out of their argument and even ones drop it
//!   (`sin(-x) = -sin(x)`, `cos(y - x) = cos(x - y)` for a canonical choice of sign);
//! - `abs`, `sign`, `min` and `max` fold constants and nesting; `min` and `max` sort and dedupe;
//! - logic folds constant operands, `not` of a comparison negates it (assumes no NaN), `x < x` is
//!   0 and `x <= x` is 1 (assumes `x` is not NaN);
//! - `select` with a constant condition is its branch, `select(c, a, a) = a`, `select(not c, a,
//!   b) = select(c, b, a)` and a nested select on the same condition takes its branch.
//!
//! Results that are NaN or infinite are allowed to differ where the inputs already were
//! (`0*(1/0)` is 0, not NaN).

use std::collections::HashMap;

use crate::expr::{apply_func, pow_f64, sign_f64, truth, Arena, CmpOp, ExprId, Func, IdMap, Node};

/// A finite integer that an `f64` represents exactly and an `i32` exponent can hold safely.
fn is_int(c: f64) -> bool {
    c.is_finite() && c.fract() == 0.0 && c.abs() < 9.0e15
}

/// The symbolic part of a term of a sum, by which like terms are collected.
#[derive(Hash, PartialEq, Eq)]
enum TermKey {
    One(ExprId),
    Many(Vec<ExprId>),
}

fn bool_f64(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

impl Arena {
    // -----------------------------------------------------------------------------------------
    // Sums.

    /// `a + b`.
    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.add_all([a, b])
    }

    /// `a - b`, stored as `a + -1*b`.
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let nb = self.neg(b);
        self.add_all([a, nb])
    }

    /// The numeric coefficient of a term and its symbolic part.
    fn term_split(&self, t: ExprId) -> (f64, TermKey) {
        match self.node(t) {
            Node::Mul(fs) => match fs.split_first() {
                Some((&c, rest)) if self.as_const(c).is_some() => {
                    let cv = self.as_const(c).unwrap_or(1.0);
                    if rest.len() == 1 {
                        (cv, TermKey::One(rest[0]))
                    } else {
                        (cv, TermKey::Many(rest.to_vec()))
                    }
                }
                _ => (1.0, TermKey::Many(fs.clone())),
            },
            _ => (1.0, TermKey::One(t)),
        }
    }

    /// The factors of a term without its numeric coefficient.
    fn term_rest(&self, t: ExprId) -> Vec<ExprId> {
        match self.node(t) {
            Node::Mul(fs) => match fs.split_first() {
                Some((&c, rest)) if self.as_const(c).is_some() => rest.to_vec(),
                _ => fs.clone(),
            },
            _ => vec![t],
        }
    }

    /// The sum of any number of terms (0 for none).
    pub fn add_all(&mut self, terms: impl IntoIterator<Item = ExprId>) -> ExprId {
        let mut constant = 0.0f64;
        let mut flat: Vec<ExprId> = Vec::new();
        for t in terms {
            match self.node(t) {
                Node::Const(b) => constant += f64::from_bits(*b),
                Node::Add(ts) => {
                    for &u in ts {
                        match self.node(u) {
                            Node::Const(b) => constant += f64::from_bits(*b),
                            _ => flat.push(u),
                        }
                    }
                }
                _ => flat.push(t),
            }
        }
        if constant.is_nan() {
            return self.constant(f64::NAN);
        }

        // Collect like terms, keeping first-appearance order (the final sort makes it canonical).
        let mut index: HashMap<TermKey, usize> = HashMap::with_capacity(flat.len());
        let mut groups: Vec<(f64, ExprId, u32)> = Vec::with_capacity(flat.len());
        for t in flat {
            let (c, key) = self.term_split(t);
            match index.get(&key) {
                Some(&i) => {
                    groups[i].0 += c;
                    groups[i].2 += 1;
                }
                None => {
                    index.insert(key, groups.len());
                    groups.push((c, t, 1));
                }
            }
        }

        let mut out: Vec<ExprId> = Vec::with_capacity(groups.len() + 1);
        let mut redo = false;
        for (c, first, count) in groups {
            if count == 1 {
                out.push(first);
                continue;
            }
            if c == 0.0 {
                // Like terms cancelled; this assumes their symbolic part is finite.
                continue;
            }
            let mut fs = self.term_rest(first);
            fs.push(self.constant(c));
            let term = self.mul_all(fs);
            match self.node(term) {
                Node::Const(v) => constant += f64::from_bits(*v),
                Node::Add(_) => {
                    redo = true;
                    out.push(term);
                }
                _ => out.push(term),
            }
        }
        if constant.is_nan() {
            return self.constant(f64::NAN);
        }
        if constant != 0.0 {
            out.push(self.constant(constant));
        }
        if redo {
            return self.add_all(out);
        }
        match out.len() {
            0 => self.constant(0.0),
            1 => out[0],
            _ => {
                self.sort_canonical(&mut out);
                self.intern(Node::Add(out))
            }
        }
    }

    // -----------------------------------------------------------------------------------------
    // Products.

    /// `-a`, stored as `-1*a`.
    pub fn neg(&mut self, a: ExprId) -> ExprId {
        let m = self.constant(-1.0);
        self.mul_all([m, a])
    }

    /// `a * b`.
    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.mul_all([a, b])
    }

    /// `a / b`, stored as `a * b^-1`.
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let m = self.constant(-1.0);
        let r = self.pow(b, m);
        self.mul_all([a, r])
    }

    /// The base and numeric exponent of a factor (`x^3` is `(x, 3)`, anything else `(f, 1)`).
    fn base_exp(&self, f: ExprId) -> (ExprId, f64) {
        if let Node::Pow(b, e) = self.node(f) {
            if let Some(c) = self.as_const(*e) {
                return (*b, c);
            }
        }
        (f, 1.0)
    }

    /// The product of any number of factors (1 for none).
    pub fn mul_all(&mut self, factors: impl IntoIterator<Item = ExprId>) -> ExprId {
        let mut coeff = 1.0f64;
        let mut flat: Vec<ExprId> = Vec::new();
        for f in factors {
            match self.node(f) {
                Node::Const(b) => coeff *= f64::from_bits(*b),
                Node::Mul(fs) => {
                    for &g in fs {
                        match self.node(g) {
                            Node::Const(b) => coeff *= f64::from_bits(*b),
                            _ => flat.push(g),
                        }
                    }
                }
                _ => flat.push(f),
            }
        }
        if coeff.is_nan() {
            return self.constant(f64::NAN);
        }
        if flat.is_empty() {
            return self.constant(coeff);
        }
        if coeff == 0.0 {
            // `x*0 = 0` assumes that the other factors are finite.
            return self.constant(0.0);
        }

        // Merge powers of the same base with numeric exponents.
        let mut index: IdMap<usize> = IdMap::with_capacity_and_hasher(flat.len(), Default::default());
        let mut groups: Vec<(ExprId, f64, ExprId, u32)> = Vec::with_capacity(flat.len());
        for f in flat {
            let (b, e) = self.base_exp(f);
            match index.get(&b) {
                Some(&i) => {
                    groups[i].1 += e;
                    groups[i].3 += 1;
                }
                None => {
                    index.insert(b, groups.len());
                    groups.push((b, e, f, 1));
                }
            }
        }
        let mut out: Vec<ExprId> = Vec::with_capacity(groups.len() + 1);
        let mut redo = false;
        for (b, e, first, count) in groups {
            let f = if count == 1 {
                first
            } else {
                let ec = self.constant(e);
                self.pow(b, ec)
            };
            match self.node(f) {
                Node::Const(v) => coeff *= f64::from_bits(*v),
                Node::Mul(_) => {
                    redo = true;
                    out.push(f);
                }
                _ => out.push(f),
            }
        }
        if redo {
            out.push(self.constant(coeff));
            return self.mul_all(out);
        }
        if coeff.is_nan() {
            return self.constant(f64::NAN);
        }
        if out.is_empty() {
            return self.constant(coeff);
        }
        if coeff == 0.0 {
            return self.constant(0.0);
        }
        self.sort_canonical(&mut out);
        if out.len() == 1 {
            if coeff == 1.0 {
                return out[0];
            }
            if let Node::Add(ts) = self.node(out[0]) {
                // A numeric factor is distributed over a sum, so that like terms meet.
                let ts = ts.clone();
                let c = self.constant(coeff);
                let terms: Vec<ExprId> = ts.into_iter().map(|t| self.mul(c, t)).collect();
                return self.add_all(terms);
            }
        }
        if coeff != 1.0 {
            out.insert(0, self.constant(coeff));
        }
        self.intern(Node::Mul(out))
    }

    // -----------------------------------------------------------------------------------------
    // Powers.

    /// `b^e`.
    pub fn pow(&mut self, b: ExprId, e: ExprId) -> ExprId {
        let cb = self.as_const(b);
        let ce = self.as_const(e);
        if let (Some(x), Some(y)) = (cb, ce) {
            return self.constant(pow_f64(x, y));
        }
        if let Some(y) = ce {
            if y == 0.0 {
                return self.constant(1.0);
            }
            if y == 1.0 {
                return b;
            }
            if is_int(y) {
                if let Node::Pow(bb, be) = *self.node(b) {
                    if let Some(a) = self.as_const(be) {
                        let ae = self.constant(a * y);
                        return self.pow(bb, ae);
                    }
                }
                if let Node::Mul(fs) = self.node(b) {
                    let fs = fs.clone();
                    let parts: Vec<ExprId> = fs.into_iter().map(|f| self.pow(f, e)).collect();
                    return self.mul_all(parts);
                }
                if let Some(nb) = self.negation_if_negative(b) {
                    let p = self.pow(nb, e);
                    return if y % 2.0 == 0.0 { p } else { self.neg(p) };
                }
            }
        }
        if cb == Some(1.0) {
            return self.constant(1.0);
        }
        self.intern(Node::Pow(b, e))
    }

    /// `b^i` for an integer exponent.
    pub fn powi(&mut self, b: ExprId, i: i64) -> ExprId {
        let e = self.constant(i as f64);
        self.pow(b, e)
    }

    /// `-e` when `e` is "negative" in the canonical sense (a negative constant, a product with a
    /// negative coefficient, or a sum whose leading term is negative), else `None`. The leading term
    /// of a sum is chosen by a sign-independent hash, so exactly one of `s` and `-s` is negative.
    pub(crate) fn negation_if_negative(&mut self, e: ExprId) -> Option<ExprId> {
        match self.node(e) {
            Node::Const(b) => {
                let v = f64::from_bits(*b);
                if v < 0.0 {
                    Some(self.constant(-v))
                } else {
                    None
                }
            }
            Node::Mul(fs) => {
                let c = fs.first().and_then(|&f| self.as_const(f))?;
                if c < 0.0 {
                    let mut rest = fs[1..].to_vec();
                    rest.push(self.constant(-c));
                    Some(self.mul_all(rest))
                } else {
                    None
                }
            }
            Node::Add(ts) => {
                let mut best: Option<(u64, f64)> = None;
                for &t in ts {
                    if self.as_const(t).is_some() {
                        continue;
                    }
                    let h = self.product_hash(&self.term_rest(t));
                    let c = self.term_split(t).0;
                    if best.is_none_or(|(bh, _)| h < bh) {
                        best = Some((h, c));
                    }
                }
                match best {
                    Some((_, c)) if c < 0.0 => Some(self.neg(e)),
                    _ => None,
                }
            }
            _ => None,
        }
    }

    // -----------------------------------------------------------------------------------------
    // Functions and tables.

    /// A built-in function of its operands. A wrong operand count gives the constant NaN.
    pub fn func(&mut self, f: Func, args: Vec<ExprId>) -> ExprId {
        if matches!(f, Func::Min | Func::Max) {
            return self.min_max(f, args);
        }
        if !f.accepts(args.len()) {
            return self.constant(f64::NAN);
        }
        let consts: Option<Vec<f64>> = args.iter().map(|&a| self.as_const(a)).collect();
        if let Some(vs) = consts {
            return self.constant(apply_func(f, &vs));
        }
        if let [u] = args[..] {
            match f {
                Func::Abs => {
                    if let Node::Func(Func::Abs, _) = self.node(u) {
                        return u;
                    }
                    if let Node::Mul(fs) = self.node(u) {
                        if let Some(c) = fs.first().and_then(|&x| self.as_const(x)) {
                            let rest = fs[1..].to_vec();
                            let r = self.mul_all(rest);
                            let a = self.func(Func::Abs, vec![r]);
                            let cc = self.constant(c.abs());
                            return self.mul(cc, a);
                        }
                    }
                    if let Some(n) = self.negation_if_negative(u) {
                        return self.func(Func::Abs, vec![n]);
                    }
                }
                Func::Sign => {
                    if let Node::Func(Func::Sign, _) = self.node(u) {
                        return u;
                    }
                    if let Node::Mul(fs) = self.node(u) {
                        if let Some(c) = fs.first().and_then(|&x| self.as_const(x)) {
                            let rest = fs[1..].to_vec();
                            let r = self.mul_all(rest);
                            let s = self.func(Func::Sign, vec![r]);
                            let cc = self.constant(sign_f64(c));
                            return self.mul(cc, s);
                        }
                    }
                    if let Some(n) = self.negation_if_negative(u) {
                        let s = self.func(Func::Sign, vec![n]);
                        return self.neg(s);
                    }
                }
                Func::Sin | Func::Tan | Func::Asin | Func::Atan | Func::Sinh | Func::Tanh => {
                    if let Some(n) = self.negation_if_negative(u) {
                        let v = self.func(f, vec![n]);
                        return self.neg(v);
                    }
                }
                Func::Cos | Func::Cosh => {
                    if let Some(n) = self.negation_if_negative(u) {
                        return self.func(f, vec![n]);
                    }
                }
                _ => {}
            }
        }
        self.intern(Node::Func(f, args))
    }

    /// `min` or `max`: flattened, constants folded, operands sorted and deduplicated. NaN constants
    /// are dropped, since `f64::min` and `f64::max` ignore NaN; no operands at all give NaN.
    fn min_max(&mut self, f: Func, args: Vec<ExprId>) -> ExprId {
        let mut flat: Vec<ExprId> = Vec::with_capacity(args.len());
        for a in args {
            match self.node(a) {
                Node::Func(g, inner) if *g == f => flat.extend(inner.iter().copied()),
                _ => flat.push(a),
            }
        }
        let mut cval: Option<f64> = None;
        let mut out: Vec<ExprId> = Vec::with_capacity(flat.len());
        for a in flat {
            match self.as_const(a) {
                Some(v) => {
                    cval = Some(match cval {
                        None => v,
                        Some(c) if f == Func::Min => c.min(v),
                        Some(c) => c.max(v),
                    })
                }
                None => out.push(a),
            }
        }
        if out.is_empty() {
            return self.constant(cval.unwrap_or(f64::NAN));
        }
        if let Some(c) = cval {
            if !c.is_nan() {
                out.push(self.constant(c));
            }
        }
        self.sort_canonical(&mut out);
        out.dedup();
        if out.len() == 1 {
            return out[0];
        }
        self.intern(Node::Func(f, out))
    }

    /// A one-operand function.
    pub fn func1(&mut self, f: Func, a: ExprId) -> ExprId {
        self.func(f, vec![a])
    }

    pub fn sin(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Sin, a)
    }

    pub fn cos(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Cos, a)
    }

    pub fn exp(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Exp, a)
    }

    pub fn ln(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Ln, a)
    }

    pub fn sqrt(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Sqrt, a)
    }

    pub fn abs(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Abs, a)
    }

    pub fn sign(&mut self, a: ExprId) -> ExprId {
        self.func1(Func::Sign, a)
    }

    /// `atan2(y, x)`.
    pub fn atan2(&mut self, y: ExprId, x: ExprId) -> ExprId {
        self.func(Func::Atan2, vec![y, x])
    }

    pub fn min(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.func(Func::Min, vec![a, b])
    }

    pub fn max(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.func(Func::Max, vec![a, b])
    }

    /// Derivative `order` of table `id` at `arg`; orders above 3 are 0 for every interpolation.
    pub fn table(&mut self, id: u32, order: u8, arg: ExprId) -> ExprId {
        if order > 3 {
            return self.constant(0.0);
        }
        self.intern(Node::Table(id, order, arg))
    }

    // -----------------------------------------------------------------------------------------
    // Comparisons, logic and selection.

    /// 1.0 if `a op b` holds, else 0.0.
    pub fn cmp(&mut self, op: CmpOp, a: ExprId, b: ExprId) -> ExprId {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(bool_f64(op.apply(x, y)));
        }
        if a == b {
            // This assumes that `a` is not NaN.
            let v = matches!(op, CmpOp::Le | CmpOp::Ge | CmpOp::Eq);
            return self.constant(bool_f64(v));
        }
        let (a, b) = if matches!(op, CmpOp::Eq | CmpOp::Ne) && self.cmp_canonical(b, a).is_lt() {
            (b, a)
        } else {
            (a, b)
        };
        self.intern(Node::Cmp(op, a, b))
    }

    /// True when the node only takes the values 0.0 and 1.0.
    pub fn is_boolean(&self, e: ExprId) -> bool {
        match self.node(e) {
            Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(_) => true,
            Node::Const(b) => {
                let v = f64::from_bits(*b);
                v == 0.0 || v == 1.0
            }
            _ => false,
        }
    }

    /// The truth of `e` as 0.0 or 1.0: `e` itself when it is boolean, else `e != 0`.
    pub fn to_bool(&mut self, e: ExprId) -> ExprId {
        if self.is_boolean(e) {
            return e;
        }
        if let Some(v) = self.as_const(e) {
            return self.constant(bool_f64(truth(v)));
        }
        let z = self.constant(0.0);
        self.cmp(CmpOp::Ne, e, z)
    }

    /// 1.0 if both operands are true (nonzero), else 0.0.
    pub fn and(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(bool_f64(truth(x) && truth(y))),
            (Some(x), None) => return if truth(x) { self.to_bool(b) } else { self.constant(0.0) },
            (None, Some(y)) => return if truth(y) { self.to_bool(a) } else { self.constant(0.0) },
            (None, None) => {}
        }
        if a == b {
            return self.to_bool(a);
        }
        let (a, b) = if self.cmp_canonical(b, a).is_lt() { (b, a) } else { (a, b) };
        self.intern(Node::And(a, b))
    }

    /// 1.0 if either operand is true (nonzero), else 0.0.
    pub fn or(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(bool_f64(truth(x) || truth(y))),
            (Some(x), None) => return if truth(x) { self.constant(1.0) } else { self.to_bool(b) },
            (None, Some(y)) => return if truth(y) { self.constant(1.0) } else { self.to_bool(a) },
            (None, None) => {}
        }
        if a == b {
            return self.to_bool(a);
        }
        let (a, b) = if self.cmp_canonical(b, a).is_lt() { (b, a) } else { (a, b) };
        self.intern(Node::Or(a, b))
    }

    /// 1.0 if the operand is false (zero), else 0.0.
    pub fn not(&mut self, a: ExprId) -> ExprId {
        if let Some(x) = self.as_const(a) {
            return self.constant(bool_f64(!truth(x)));
        }
        match *self.node(a) {
            Node::Not(x) => self.to_bool(x),
            // This assumes that the operands are not NaN.
            Node::Cmp(op, l, r) => self.cmp(op.negate(), l, r),
            _ => self.intern(Node::Not(a)),
        }
    }

    /// `if c { a } else { b }`, with `c` true when nonzero.
    pub fn select(&mut self, c: ExprId, a: ExprId, b: ExprId) -> ExprId {
        if let Some(x) = self.as_const(c) {
            return if truth(x) { a } else { b };
        }
        if a == b {
            return a;
        }
        match *self.node(c) {
            Node::Not(x) => return self.select(x, b, a),
            Node::Cmp(CmpOp::Ne, l, r) if self.is_const(r, 0.0) => return self.select(l, a, b),
            Node::Cmp(CmpOp::Ne, l, r) if self.is_const(l, 0.0) => return self.select(r, a, b),
            _ => {}
        }
        let a2 = match *self.node(a) {
            Node::Select(c2, x, _) if c2 == c => x,
            _ => a,
        };
        let b2 = match *self.node(b) {
            Node::Select(c2, _, y) if c2 == c => y,
            _ => b,
        };
        if a2 != a || b2 != b {
            return self.select(c, a2, b2);
        }
        self.intern(Node::Select(c, a, b))
    }
}
