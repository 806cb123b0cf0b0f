//! The hash-consed symbolic expression DAG.
//!
//! This module owns the expression vocabulary ([`Var`], [`Func`], [`CmpOp`], [`Node`]), the
//! [`Arena`] that stores every node exactly once (structurally equal nodes share one [`ExprId`]),
//! the canonical operand order, the traversals (topological order, use counts, free variables,
//! substitution), the reference evaluator [`eval`], the scalar semantics shared by every evaluator
//! ([`pow_f64`], [`apply_func`], [`truth`]), and [`float_literal_tokens`] for emitting constants.
//! The simplifying constructors (`add`, `mul`, `pow`, ...) live in [`crate::simplify`].
//!
//! Semantics, which the tape, the interpreter and the generated code must all follow:
//! - every value is an `f64`; `Cmp`, `And`, `Or` and `Not` yield 1.0 for true and 0.0 for false;
//! - a value is true when it is not 0.0 (so NaN is true), see [`truth`];
//! - `Select(c, a, b)` is `a` when `c` is true, else `b`, and may evaluate both branches;
//! - `Add` and `Mul` fold left over their operands in the stored order;
//! - `Pow` follows [`pow_f64`], functions follow [`apply_func`], `Sign(0) = 0`;
//! - `Table(id, k, x)` is the `k`-th derivative of table `id` at `x` (see [`crate::table`]), NaN for
//!   an unknown table.

use std::collections::{BTreeSet, HashMap, HashSet};
use std::hash::Hasher;

use proc_macro2::TokenStream;
use quote::quote;

use crate::table::TableData;

/// The handle of a node in an [`Arena`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct ExprId(pub u32);

impl ExprId {
    /// The position of the node in its arena.
    #[inline]
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// An array index inside a variable.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Index {
    /// The enclosing loop variable plus an offset.
    Loop(i32),
    /// A 1-based constant index.
    Const(i64),
    /// The array size plus an offset: `End(0)` is `n`, `End(-1)` is `n - 1`.
    End(i64),
}

/// A leaf of an expression.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Var {
    Time,
    Param(u32),
    ParamElem(u32, Index),
    Input(u32),
    State(u32),
    StateElem(u32, Index),
    /// The numeric value of the enclosing loop variable (1-based).
    LoopIndex,
    /// The 1-based number of element `i + k` of the enclosing loop, wrapped by the evaluator the
    /// same way as `Index::Loop(k)`; `LoopIndexAt(0)` has the value of `LoopIndex`.
    LoopIndexAt(i32),
    /// A free symbol for the compiler's own use (placeholders, virtual displacements,
    /// accelerations).
    Sym(u32),
    /// A discrete variable: constant between events, so a constant for the Jacobian.
    Discrete(u32),
    /// The value of reduction `k` of the arena ([`Arena::sum_info`]): the sum of its body over
    /// every element of its range. It is a leaf for every traversal: the body is an expression in
    /// loop-relative terms of its own, evaluated by the reduction, never in the context of the
    /// expression that reads the sum (so a sum is loop-invariant wherever it is used).
    Sum(u32),
}

/// A reduction `sum(i in 1..size, body)`: `body` reads arrays relative to its own running index
/// (`Index::Loop(k)`, `LoopIndexAt(k)`), wrapping modulo the size when `cyclic`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub struct SumInfo {
    pub size: u32,
    pub cyclic: bool,
    pub body: ExprId,
}

/// True for the variables that are relative to the running index of a loop or a reduction.
pub fn is_loop_relative(v: Var) -> bool {
    matches!(
        v,
        Var::StateElem(_, Index::Loop(_))
            | Var::ParamElem(_, Index::Loop(_))
            | Var::LoopIndex
            | Var::LoopIndexAt(_)
    )
}

/// The built-in functions.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    /// `atan2(y, x)`, operands in that order.
    Atan2,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Log10,
    Sqrt,
    Abs,
    /// -1, 0 or 1; 0 at zero (unlike `f64::signum`) and for NaN.
    Sign,
    /// Variadic (one or more operands), ignores NaN operands like `f64::min`.
    Min,
    /// Variadic (one or more operands), ignores NaN operands like `f64::max`.
    Max,
    /// The largest integer not above the operand; derivative 0.
    Floor,
}

impl Func {
    /// Every function, in declaration order.
    pub const ALL: [Func; 19] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Asin,
        Func::Acos,
        Func::Atan,
        Func::Atan2,
        Func::Sinh,
        Func::Cosh,
        Func::Tanh,
        Func::Exp,
        Func::Ln,
        Func::Log10,
        Func::Sqrt,
        Func::Abs,
        Func::Sign,
        Func::Min,
        Func::Max,
        Func::Floor,
    ];

    /// The name of the function in the model language.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Atan2 => "atan2",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Log10 => "log10",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Sign => "sign",
            Func::Min => "min",
            Func::Max => "max",
            Func::Floor => "floor",
        }
    }

    /// The function of a model-language name; `log` is `ln`.
    pub fn from_name(name: &str) -> Option<Func> {
        if name == "log" {
            return Some(Func::Ln);
        }
        Func::ALL.iter().copied().find(|f| f.name() == name)
    }

    /// The number of operands, or `None` for the variadic `Min` and `Max`.
    pub fn arity(self) -> Option<usize> {
        match self {
            Func::Atan2 => Some(2),
            Func::Min | Func::Max => None,
            _ => Some(1),
        }
    }

    /// True when the operand count is acceptable.
    pub fn accepts(self, n: usize) -> bool {
        match self.arity() {
            Some(k) => n == k,
            None => n >= 1,
        }
    }
}

/// A comparison; the node yields 1.0 when it holds, else 0.0.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum CmpOp {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

impl CmpOp {
    /// The operator as written in the model language.
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
            CmpOp::Eq => "==",
            CmpOp::Ne => "!=",
        }
    }

    /// The comparison that holds exactly when this one does not (for operands that are not NaN).
    pub fn negate(self) -> CmpOp {
        match self {
            CmpOp::Lt => CmpOp::Ge,
            CmpOp::Le => CmpOp::Gt,
            CmpOp::Gt => CmpOp::Le,
            CmpOp::Ge => CmpOp::Lt,
            CmpOp::Eq => CmpOp::Ne,
            CmpOp::Ne => CmpOp::Eq,
        }
    }

    /// The comparison with its operands exchanged: `a < b` is `b > a`.
    pub fn swap(self) -> CmpOp {
        match self {
            CmpOp::Lt => CmpOp::Gt,
            CmpOp::Le => CmpOp::Ge,
            CmpOp::Gt => CmpOp::Lt,
            CmpOp::Ge => CmpOp::Le,
            CmpOp::Eq => CmpOp::Eq,
            CmpOp::Ne => CmpOp::Ne,
        }
    }

    /// IEEE comparison of two values.
    #[inline]
    pub fn apply(self, a: f64, b: f64) -> bool {
        match self {
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
        }
    }
}

/// One node of the DAG. Nodes are built by the [`Arena`] constructors, which keep them canonical:
/// `Add` and `Mul` are flat, have at least two operands in canonical order and at most one
/// constant (first); `Const` holds canonical bits (no -0.0, one NaN).
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// The bits of an `f64`.
    Const(u64),
    Var(Var),
    Add(Vec<ExprId>),
    Mul(Vec<ExprId>),
    Pow(ExprId, ExprId),
    Func(Func, Vec<ExprId>),
    /// Table id, derivative order, argument.
    Table(u32, u8, ExprId),
    /// 1.0 if the comparison holds, else 0.0.
    Cmp(CmpOp, ExprId, ExprId),
    And(ExprId, ExprId),
    Or(ExprId, ExprId),
    Not(ExprId),
    /// Condition (true when nonzero), then-value, else-value.
    Select(ExprId, ExprId, ExprId),
}

impl Node {
    /// The `i`-th operand, in stored order.
    #[inline]
    pub fn child_at(&self, i: usize) -> Option<ExprId> {
        match self {
            Node::Const(_) | Node::Var(_) => None,
            Node::Add(v) | Node::Mul(v) | Node::Func(_, v) => v.get(i).copied(),
            Node::Pow(a, b) | Node::Cmp(_, a, b) | Node::And(a, b) | Node::Or(a, b) => match i {
                0 => Some(*a),
                1 => Some(*b),
                _ => None,
            },
            Node::Table(_, _, a) | Node::Not(a) => (i == 0).then_some(*a),
            Node::Select(c, a, b) => match i {
                0 => Some(*c),
                1 => Some(*a),
                2 => Some(*b),
                _ => None,
            },
        }
    }

    /// The operands, in stored order.
    pub fn children(&self) -> impl Iterator<Item = ExprId> + '_ {
        (0..).map_while(move |i| self.child_at(i))
    }

    /// The operands as a vector.
    pub fn children_vec(&self) -> Vec<ExprId> {
        self.children().collect()
    }
}

/// The canonical `f64` of a value: -0.0 becomes 0.0 and every NaN the same NaN.
#[inline]
pub fn canonical_f64(v: f64) -> f64 {
    if v.is_nan() {
        f64::NAN
    } else if v == 0.0 {
        0.0
    } else {
        v
    }
}

/// A fast hasher for maps and sets keyed by [`ExprId`] (a multiplicative hash of the id).
#[derive(Clone, Copy, Default)]
pub struct IdHasher(u64);

impl Hasher for IdHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
    }

    fn write_u32(&mut self, i: u32) {
        self.0 = (self.0 ^ i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }

    fn finish(&self) -> u64 {
        self.0 ^ (self.0 >> 29)
    }
}

/// A hash map keyed by [`ExprId`] with the fast [`IdHasher`].
pub type IdMap<V> = HashMap<ExprId, V, std::hash::BuildHasherDefault<IdHasher>>;
/// A hash set of [`ExprId`] with the fast [`IdHasher`].
pub type IdSet = HashSet<ExprId, std::hash::BuildHasherDefault<IdHasher>>;

// ---------------------------------------------------------------------------------------------
// Canonical order.

/// The leading part of a sort key: what a node "is about" for ordering.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
pub(crate) enum Lead {
    Num(u64),
    Var(Var),
    Hash(u64),
}

/// The structural sort key of a node. It depends only on the structure (never on ids), so the
/// canonical operand order does not depend on construction order; ids break ties only on hash
/// collisions.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
pub(crate) struct SortKey {
    /// Constants, then variables, then functions, tables, symbolic powers, sums and logic.
    pub(crate) rank: u8,
    pub(crate) lead: Lead,
    /// For `x^k` with a constant `k`, the order bits of `k` (1 for a plain node), so that powers sort
    /// beside their base.
    pub(crate) exp: u64,
    /// The structural hash.
    pub(crate) hash: u64,
}

/// Bits of a float whose unsigned order is the float's total order.
pub(crate) fn order_bits(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// A deterministic hasher (FNV-1a over little-endian bytes, with a final mix), so structural
/// hashes and therefore operand order are the same on every run and every platform.
pub(crate) struct StableHasher(u64);

impl StableHasher {
    pub(crate) fn new() -> Self {
        StableHasher(0xcbf2_9ce4_8422_2325)
    }
}

impl Hasher for StableHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn write_u32(&mut self, i: u32) {
        self.write(&i.to_le_bytes());
    }

    fn write_u64(&mut self, i: u64) {
        self.write(&i.to_le_bytes());
    }

    fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// Feeds a variable to the hasher field by field with fixed widths, so the hash (and with it the
/// canonical order) is the same on every platform.
fn hash_var(h: &mut StableHasher, v: Var) {
    let index = |h: &mut StableHasher, i: Index| match i {
        Index::Loop(k) => {
            h.write_u8(0);
            h.write_i64(k as i64);
        }
        Index::Const(k) => {
            h.write_u8(1);
            h.write_i64(k);
        }
        Index::End(k) => {
            h.write_u8(2);
            h.write_i64(k);
        }
    };
    match v {
        Var::Time => h.write_u8(0),
        Var::Param(k) => {
            h.write_u8(1);
            h.write_u32(k);
        }
        Var::ParamElem(k, i) => {
            h.write_u8(2);
            h.write_u32(k);
            index(h, i);
        }
        Var::Input(k) => {
            h.write_u8(3);
            h.write_u32(k);
        }
        Var::State(k) => {
            h.write_u8(4);
            h.write_u32(k);
        }
        Var::StateElem(k, i) => {
            h.write_u8(5);
            h.write_u32(k);
            index(h, i);
        }
        Var::LoopIndex => h.write_u8(6),
        Var::LoopIndexAt(k) => {
            h.write_u8(7);
            h.write_i64(k as i64);
        }
        Var::Sym(k) => {
            h.write_u8(8);
            h.write_u32(k);
        }
        Var::Discrete(k) => {
            h.write_u8(9);
            h.write_u32(k);
        }
        Var::Sum(k) => {
            h.write_u8(10);
            h.write_u32(k);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The arena.

/// The hash-consed store of expression nodes.
///
/// Every node is stored once; the constructors (in [`crate::simplify`]) simplify locally and then
/// look the node up, so structurally equal expressions get the same [`ExprId`]. Ids are only
/// meaningful in the arena that made them; passing an id from another arena is a caller bug and may
/// panic.
#[derive(Clone, Default)]
pub struct Arena {
    nodes: Vec<Node>,
    keys: Vec<SortKey>,
    map: HashMap<Node, ExprId>,
    /// The reductions read by [`Var::Sum`], each stored once.
    sums: Vec<SumInfo>,
    sum_map: HashMap<SumInfo, u32>,
}

impl std::fmt::Debug for Arena {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Arena").field("len", &self.nodes.len()).finish()
    }
}

impl Arena {
    pub fn new() -> Self {
        Arena::default()
    }

    /// The node behind an id.
    #[inline]
    pub fn node(&self, e: ExprId) -> &Node {
        &self.nodes[e.index()]
    }

    /// The number of distinct nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The value of a constant node.
    #[inline]
    pub fn as_const(&self, e: ExprId) -> Option<f64> {
        match self.node(e) {
            Node::Const(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }

    /// True when `e` is the constant `v` (never for NaN).
    #[inline]
    pub fn is_const(&self, e: ExprId, v: f64) -> bool {
        self.as_const(e) == Some(v)
    }

    /// The node of a constant, canonicalized (-0.0 is 0.0, every NaN the same NaN).
    pub fn constant(&mut self, v: f64) -> ExprId {
        self.intern(Node::Const(canonical_f64(v).to_bits()))
    }

    pub fn zero(&mut self) -> ExprId {
        self.constant(0.0)
    }

    pub fn one(&mut self) -> ExprId {
        self.constant(1.0)
    }

    /// The node of a variable.
    pub fn var(&mut self, v: Var) -> ExprId {
        self.intern(Node::Var(v))
    }

    /// The sum of `body` over `i in 1..size` (a [`Var::Sum`] leaf); 0 for a body that is 0.
    pub fn sum(&mut self, size: u32, cyclic: bool, body: ExprId) -> ExprId {
        if self.is_const(body, 0.0) {
            return self.zero();
        }
        let info = SumInfo { size, cyclic, body };
        let k = match self.sum_map.get(&info) {
            Some(&k) => k,
            None => {
                let k = u32::try_from(self.sums.len()).expect("more than 2^32 sums");
                self.sums.push(info);
                self.sum_map.insert(info, k);
                k
            }
        };
        self.var(Var::Sum(k))
    }

    /// The reduction behind `Var::Sum(k)`.
    pub fn sum_info(&self, k: u32) -> SumInfo {
        self.sums[k as usize]
    }

    /// The number of reductions stored.
    pub fn n_sums(&self) -> usize {
        self.sums.len()
    }

    /// Every reduction that evaluating `roots` needs, directly or through the bodies of other
    /// reductions, in increasing order: a body only reads reductions made before it, so this is
    /// an evaluation order.
    pub fn sums_needed(&self, roots: &[ExprId]) -> Vec<u32> {
        let mut found: BTreeSet<u32> = BTreeSet::new();
        let mut stack: Vec<ExprId> = roots.to_vec();
        while let Some(e) = stack.pop() {
            for v in self.free_vars(e) {
                if let Var::Sum(k) = v {
                    if found.insert(k) {
                        stack.push(self.sums[k as usize].body);
                    }
                }
            }
        }
        found.into_iter().collect()
    }

    /// Stores a node as it is (no simplification) and returns its id. The caller guarantees the
    /// node is canonical (see [`Node`]); the simplifying constructors are the only users.
    pub(crate) fn intern(&mut self, node: Node) -> ExprId {
        if let Some(&id) = self.map.get(&node) {
            return id;
        }
        let key = self.sort_key(&node);
        let id = ExprId(u32::try_from(self.nodes.len()).expect("more than 2^32 expression nodes"));
        self.nodes.push(node.clone());
        self.keys.push(key);
        self.map.insert(node, id);
        id
    }

    /// The structural hash of a stored node (independent of ids).
    #[inline]
    pub(crate) fn hash_of(&self, e: ExprId) -> u64 {
        self.keys[e.index()].hash
    }

    /// The canonical order of two nodes: a structural key, then the id (only on hash collisions).
    #[inline]
    pub fn cmp_canonical(&self, a: ExprId, b: ExprId) -> std::cmp::Ordering {
        if a == b {
            return std::cmp::Ordering::Equal;
        }
        self.keys[a.index()].cmp(&self.keys[b.index()]).then(a.cmp(&b))
    }

    /// Sorts operands into canonical order.
    pub(crate) fn sort_canonical(&self, v: &mut [ExprId]) {
        v.sort_by(|&a, &b| self.cmp_canonical(a, b));
    }

    /// The hash of a product of the given factors without its numeric coefficient; for one factor
    /// it is that factor's hash. Used to pick a sign-independent leading term.
    pub(crate) fn product_hash(&self, factors: &[ExprId]) -> u64 {
        if factors.len() == 1 {
            return self.hash_of(factors[0]);
        }
        let mut h = StableHasher::new();
        h.write_u8(3);
        for &f in factors {
            h.write_u64(self.hash_of(f));
        }
        h.finish()
    }

    fn structural_hash(&self, node: &Node) -> u64 {
        let mut h = StableHasher::new();
        let kids = |h: &mut StableHasher, tag: u8, v: &[ExprId]| {
            h.write_u8(tag);
            for &c in v {
                h.write_u64(self.hash_of(c));
            }
        };
        match node {
            Node::Const(b) => {
                h.write_u8(0);
                h.write_u64(*b);
            }
            Node::Var(v) => {
                h.write_u8(1);
                hash_var(&mut h, *v);
            }
            Node::Add(v) => kids(&mut h, 2, v),
            Node::Mul(v) => kids(&mut h, 3, v),
            Node::Pow(a, b) => kids(&mut h, 4, &[*a, *b]),
            Node::Func(f, v) => {
                h.write_u8(5);
                h.write_u8(*f as u8);
                kids(&mut h, 5, v);
            }
            Node::Table(id, k, a) => {
                h.write_u8(6);
                h.write_u32(*id);
                h.write_u8(*k);
                kids(&mut h, 6, &[*a]);
            }
            Node::Cmp(op, a, b) => {
                h.write_u8(7);
                h.write_u8(*op as u8);
                kids(&mut h, 7, &[*a, *b]);
            }
            Node::And(a, b) => kids(&mut h, 8, &[*a, *b]),
            Node::Or(a, b) => kids(&mut h, 9, &[*a, *b]),
            Node::Not(a) => kids(&mut h, 10, &[*a]),
            Node::Select(c, a, b) => kids(&mut h, 11, &[*c, *a, *b]),
        }
        h.finish()
    }

    fn sort_key(&self, node: &Node) -> SortKey {
        let hash = self.structural_hash(node);
        let one = order_bits(1.0);
        let plain = |rank: u8| SortKey { rank, lead: Lead::Hash(hash), exp: one, hash };
        match node {
            Node::Const(b) => {
                SortKey { rank: 0, lead: Lead::Num(order_bits(f64::from_bits(*b))), exp: one, hash }
            }
            Node::Var(v) => SortKey { rank: 1, lead: Lead::Var(*v), exp: one, hash },
            Node::Func(..) => plain(2),
            Node::Table(..) => plain(3),
            Node::Pow(b, e) => {
                let kb = self.keys[b.index()];
                let exp = match self.as_const(*e) {
                    Some(c) => order_bits(c),
                    None => u64::MAX,
                };
                SortKey { rank: kb.rank, lead: kb.lead, exp, hash }
            }
            Node::Mul(fs) => match fs.iter().find(|&&f| self.as_const(f).is_none()) {
                Some(f) => {
                    let kf = self.keys[f.index()];
                    SortKey { rank: kf.rank, lead: kf.lead, exp: kf.exp, hash }
                }
                None => plain(5),
            },
            Node::Add(_) => plain(6),
            Node::Cmp(..) => plain(7),
            Node::Not(_) => plain(8),
            Node::And(..) => plain(9),
            Node::Or(..) => plain(10),
            Node::Select(..) => plain(11),
        }
    }

    // -----------------------------------------------------------------------------------------
    // Traversals.

    /// Appends to `out`, children before parents, every node reachable from `roots` that is not in
    /// `seen` and for which `skip` is false (the traversal does not descend below skipped nodes).
    /// Iterative, so deep expressions cannot overflow the stack.
    pub(crate) fn topo_into(
        &self,
        roots: &[ExprId],
        seen: &mut IdSet,
        out: &mut Vec<ExprId>,
        skip: &dyn Fn(ExprId) -> bool,
    ) {
        let mut stack: Vec<(ExprId, usize)> = Vec::new();
        for &r in roots {
            if skip(r) || !seen.insert(r) {
                continue;
            }
            stack.push((r, 0));
            while let Some(top) = stack.last_mut() {
                let (id, i) = *top;
                match self.node(id).child_at(i) {
                    Some(c) => {
                        top.1 += 1;
                        if !skip(c) && seen.insert(c) {
                            stack.push((c, 0));
                        }
                    }
                    None => {
                        stack.pop();
                        out.push(id);
                    }
                }
            }
        }
    }

    /// Every node reachable from `roots`, children before parents. Deterministic: a depth-first
    /// post-order over the roots in order and the operands in stored order.
    pub fn topo_order(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut seen = IdSet::default();
        let mut out = Vec::new();
        self.topo_into(roots, &mut seen, &mut out, &|_| false);
        out
    }

    /// For every node reachable from `roots`: how many operand slots of reachable nodes refer to it,
    /// plus one for each occurrence in `roots`.
    pub fn use_counts(&self, roots: &[ExprId]) -> HashMap<ExprId, u32> {
        let order = self.topo_order(roots);
        let mut counts: HashMap<ExprId, u32> = order.iter().map(|&e| (e, 0)).collect();
        for &e in &order {
            for c in self.node(e).children() {
                *counts.entry(c).or_insert(0) += 1;
            }
        }
        for &r in roots {
            *counts.entry(r).or_insert(0) += 1;
        }
        counts
    }

    /// The variables an expression mentions.
    pub fn free_vars(&self, e: ExprId) -> BTreeSet<Var> {
        self.free_vars_many(&[e])
    }

    /// The variables any of the expressions mentions.
    pub fn free_vars_many(&self, roots: &[ExprId]) -> BTreeSet<Var> {
        self.topo_order(roots)
            .into_iter()
            .filter_map(|e| match self.node(e) {
                Node::Var(v) => Some(*v),
                _ => None,
            })
            .collect()
    }

    /// True when the expression mentions `v`.
    pub fn depends_on(&self, e: ExprId, v: Var) -> bool {
        self.topo_order(&[e]).into_iter().any(|n| matches!(self.node(n), Node::Var(w) if *w == v))
    }

    /// The number of distinct nodes reachable from `roots` (the size of the DAG, not of the tree).
    pub fn dag_size(&self, roots: &[ExprId]) -> usize {
        self.topo_order(roots).len()
    }

    /// Replaces variables: `f` returns the replacement of a variable, or `None` to keep it. The
    /// expression is rebuilt through the simplifying constructors. Memoised over the DAG, so the
    /// cost is linear in the number of distinct nodes and `f` is called once per distinct variable.
    pub fn substitute(&mut self, e: ExprId, f: &mut dyn FnMut(&mut Arena, Var) -> Option<ExprId>) -> ExprId {
        self.substitute_many(&[e], f)[0]
    }

    /// [`Arena::substitute`] over several roots with one shared memo.
    pub fn substitute_many(
        &mut self,
        roots: &[ExprId],
        f: &mut dyn FnMut(&mut Arena, Var) -> Option<ExprId>,
    ) -> Vec<ExprId> {
        let order = self.topo_order(roots);
        let mut map: IdMap<ExprId> = IdMap::with_capacity_and_hasher(order.len(), Default::default());
        let mut kids: Vec<ExprId> = Vec::new();
        for id in order {
            let new = match self.node(id) {
                Node::Const(_) => id,
                &Node::Var(v) => match f(self, v) {
                    Some(r) => r,
                    None => match v {
                        // The body of a reduction is rewritten too, except for what is bound to
                        // the reduction's own running index.
                        Var::Sum(k) => {
                            let info = self.sums[k as usize];
                            let body = self.substitute_many(&[info.body], &mut |a: &mut Arena, v: Var| {
                                if is_loop_relative(v) {
                                    None
                                } else {
                                    f(a, v)
                                }
                            })[0];
                            if body == info.body {
                                id
                            } else {
                                self.sum(info.size, info.cyclic, body)
                            }
                        }
                        _ => id,
                    },
                },
                node => {
                    kids.clear();
                    let mut changed = false;
                    for c in node.children() {
                        let m = map.get(&c).copied().unwrap_or(c);
                        changed |= m != c;
                        kids.push(m);
                    }
                    if changed {
                        self.rebuild(id, &kids)
                    } else {
                        id
                    }
                }
            };
            map.insert(id, new);
        }
        roots.iter().map(|r| map.get(r).copied().unwrap_or(*r)).collect()
    }

    /// The node `id` with its operands replaced by `kids` (same count and order), built through the
    /// simplifying constructors.
    pub fn rebuild(&mut self, id: ExprId, kids: &[ExprId]) -> ExprId {
        let k = |i: usize| kids.get(i).copied().unwrap_or(id);
        match self.node(id).clone() {
            Node::Const(_) | Node::Var(_) => id,
            Node::Add(_) => self.add_all(kids.iter().copied()),
            Node::Mul(_) => self.mul_all(kids.iter().copied()),
            Node::Pow(..) => self.pow(k(0), k(1)),
            Node::Func(f, _) => self.func(f, kids.to_vec()),
            Node::Table(t, o, _) => self.table(t, o, k(0)),
            Node::Cmp(op, ..) => self.cmp(op, k(0), k(1)),
            Node::And(..) => self.and(k(0), k(1)),
            Node::Or(..) => self.or(k(0), k(1)),
            Node::Not(_) => self.not(k(0)),
            Node::Select(..) => self.select(k(0), k(1), k(2)),
        }
    }

    /// Builds a node of any kind through the simplifying constructors (the operands must already
    /// be in this arena; their order is irrelevant for commutative nodes).
    pub fn make(&mut self, node: Node) -> ExprId {
        match node {
            Node::Const(b) => self.constant(f64::from_bits(b)),
            Node::Var(v) => self.var(v),
            Node::Add(v) => self.add_all(v),
            Node::Mul(v) => self.mul_all(v),
            Node::Pow(a, b) => self.pow(a, b),
            Node::Func(f, v) => self.func(f, v),
            Node::Table(t, o, a) => self.table(t, o, a),
            Node::Cmp(op, a, b) => self.cmp(op, a, b),
            Node::And(a, b) => self.and(a, b),
            Node::Or(a, b) => self.or(a, b),
            Node::Not(a) => self.not(a),
            Node::Select(c, a, b) => self.select(c, a, b),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Scalar semantics shared by every evaluator.

/// Whether a value counts as true: anything but 0.0 (NaN is true).
#[inline(always)]
pub fn truth(x: f64) -> bool {
    x != 0.0
}

#[inline(always)]
fn bool_f64(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// `b^e` as every evaluator computes it, mirroring what the emitted code writes: `sqrt` for 0.5,
/// `1/sqrt` for -0.5, `b*b` for 2, `powi` for other integers of magnitude below 10^6, else `powf`.
#[inline]
pub fn pow_f64(b: f64, e: f64) -> f64 {
    if e == 0.5 {
        b.sqrt()
    } else if e == -0.5 {
        1.0 / b.sqrt()
    } else if e == 1.0 {
        b
    } else if e == 2.0 {
        b * b
    } else if e.fract() == 0.0 && e.abs() < 1e6 {
        b.powi(e as i32)
    } else {
        b.powf(e)
    }
}

/// The sign of `x`: -1, 0 or 1 (0 at zero and for NaN). The simplifier folds constants with it and
/// the interpreter evaluates with it; it is the run-time crate's function that generated code calls.
pub use afc_runtime::sign as sign_f64;

/// A one-operand function; NaN for `Atan2`, and `Min`/`Max` of one operand is the operand.
#[inline]
pub fn apply_func1(f: Func, x: f64) -> f64 {
    match f {
        Func::Sin => x.sin(),
        Func::Cos => x.cos(),
        Func::Tan => x.tan(),
        Func::Asin => x.asin(),
        Func::Acos => x.acos(),
        Func::Atan => x.atan(),
        Func::Atan2 => f64::NAN,
        Func::Sinh => x.sinh(),
        Func::Cosh => x.cosh(),
        Func::Tanh => afc_runtime::tanh(x),
        Func::Exp => x.exp(),
        Func::Ln => x.ln(),
        Func::Log10 => x.log10(),
        Func::Sqrt => x.sqrt(),
        Func::Abs => x.abs(),
        Func::Sign => sign_f64(x),
        Func::Min | Func::Max => x,
        Func::Floor => afc_runtime::floor(x),
    }
}

/// A two-operand function (`Atan2`, `Min`, `Max`); NaN for the others.
#[inline]
pub fn apply_func2(f: Func, a: f64, b: f64) -> f64 {
    match f {
        Func::Atan2 => a.atan2(b),
        Func::Min => a.min(b),
        Func::Max => a.max(b),
        _ => f64::NAN,
    }
}

/// Any function over its operands; NaN for a wrong operand count. `Min` and `Max` fold left.
pub fn apply_func(f: Func, args: &[f64]) -> f64 {
    match (f, args) {
        (Func::Min | Func::Max, [first, rest @ ..]) => {
            rest.iter().fold(*first, |acc, &x| if f == Func::Min { acc.min(x) } else { acc.max(x) })
        }
        (Func::Atan2, [a, b]) => apply_func2(f, *a, *b),
        (_, [x]) if f.arity() == Some(1) => apply_func1(f, *x),
        _ => f64::NAN,
    }
}

/// The value of a node given the values of its operands (`get`), the variables and the tables.
#[inline]
pub(crate) fn node_value(
    node: &Node,
    get: &dyn Fn(ExprId) -> f64,
    vars: &mut dyn FnMut(Var) -> f64,
    tables: &[TableData],
) -> f64 {
    match node {
        Node::Const(b) => f64::from_bits(*b),
        Node::Var(v) => vars(*v),
        Node::Add(v) => match v.split_first() {
            Some((&first, rest)) => rest.iter().fold(get(first), |acc, &x| acc + get(x)),
            None => 0.0,
        },
        Node::Mul(v) => match v.split_first() {
            Some((&first, rest)) => rest.iter().fold(get(first), |acc, &x| acc * get(x)),
            None => 1.0,
        },
        Node::Pow(a, b) => pow_f64(get(*a), get(*b)),
        Node::Func(f, v) => match v.as_slice() {
            [x] if f.arity() != Some(2) => apply_func1(*f, get(*x)),
            [x, y] => apply_func2(*f, get(*x), get(*y)),
            _ => {
                let xs: Vec<f64> = v.iter().map(|&x| get(x)).collect();
                apply_func(*f, &xs)
            }
        },
        Node::Table(t, k, a) => match tables.get(*t as usize) {
            Some(data) => data.eval(*k, get(*a)),
            None => f64::NAN,
        },
        Node::Cmp(op, a, b) => bool_f64(op.apply(get(*a), get(*b))),
        Node::And(a, b) => bool_f64(truth(get(*a)) && truth(get(*b))),
        Node::Or(a, b) => bool_f64(truth(get(*a)) || truth(get(*b))),
        Node::Not(a) => bool_f64(!truth(get(*a))),
        Node::Select(c, a, b) => {
            if truth(get(*c)) {
                get(*a)
            } else {
                get(*b)
            }
        }
    }
}

/// Evaluates an expression: each distinct node once, in topological order. `tables[id]` is table
/// `id`. This is the simple reference against which [`crate::tape::Tape`] is tested.
pub fn eval(arena: &Arena, e: ExprId, vars: &mut dyn FnMut(Var) -> f64, tables: &[TableData]) -> f64 {
    eval_many(arena, &[e], vars, tables)[0]
}

/// [`eval`] of several roots sharing the evaluation of common nodes.
pub fn eval_many(
    arena: &Arena,
    roots: &[ExprId],
    vars: &mut dyn FnMut(Var) -> f64,
    tables: &[TableData],
) -> Vec<f64> {
    let order = arena.topo_order(roots);
    let mut vals: IdMap<f64> = IdMap::with_capacity_and_hasher(order.len(), Default::default());
    for id in order {
        let v = {
            let get = |c: ExprId| vals.get(&c).copied().unwrap_or(f64::NAN);
            node_value(arena.node(id), &get, vars, tables)
        };
        vals.insert(id, v);
    }
    roots.iter().map(|r| vals.get(r).copied().unwrap_or(f64::NAN)).collect()
}

// ---------------------------------------------------------------------------------------------
// Float literals for emitted code.

/// An exact Rust `f64` literal for `v`: the shortest digits that round-trip (`{:?}`), with an `f64`
/// suffix (`0.1f64`, `1e-300f64`, `2.0f64`); a negative value as `(-2.5f64)`; non-finite values as
/// `f64::INFINITY`, `f64::NEG_INFINITY` and `f64::NAN`.
pub fn float_literal_tokens(v: f64) -> TokenStream {
    if v.is_nan() {
        return quote!(f64::NAN);
    }
    if v == f64::INFINITY {
        return quote!(f64::INFINITY);
    }
    if v == f64::NEG_INFINITY {
        return quote!(f64::NEG_INFINITY);
    }
    let a = v.abs();
    let text = format!("{a:?}f64");
    let lit = match text.parse::<proc_macro2::Literal>() {
        Ok(l) => l,
        Err(_) => proc_macro2::Literal::f64_suffixed(a),
    };
    if v.is_sign_negative() {
        quote!((-#lit))
    } else {
        quote!(#lit)
    }
}
