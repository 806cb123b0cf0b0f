//! Lowering a set of expressions to one Cranelift function: a kernel.
//!
//! A kernel evaluates its roots for every element `i in 0..n_iter` of a loop and either stores
//! root `k` at `dst[k][i]` ([`Mode::Store`]) or adds its one root over the elements and stores the
//! total at `dst[0][0]` ([`Mode::Accumulate`], for reductions). A scalar group of expressions is a
//! kernel run for one element. The loop is a loop in the machine code, so the code size does not
//! depend on the array sizes, which are read at run time from the [`Env`].
//!
//! Nodes that do not depend on the running element are computed once before the loop (the same
//! hoisting the Rust emitter does); the rest in the loop body, each node once, in the topological
//! order of the DAG and with the operand order of [`crate::tape`], so that the values are those
//! of the interpreter. As in the emitted code, the elements where no cyclic index wraps run a
//! body without the wrap tests (the elements before and after them a general body), and a value
//! that the next element needs again (`T[i]` there is `T[i-1]` here) is carried to it. Math
//! functions with a machine instruction (`sqrt`, `abs`, `floor`, `min`, `max`, `sign`) are
//! inline; the others call the Rust functions in [`super::symbols`]. Tables of up to
//! [`INLINE_TABLE_KNOTS`] knots are inline too: their segment is chosen by comparisons against the
//! knots and its coefficients by selects among constants. Comparisons and logical
//! operations keep their condition for the selects that use them instead of testing their 1.0
//! or 0.0 again.

use std::collections::{HashMap, HashSet};

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{types, AbiParam, Block, FuncRef, InstBuilder, MemFlagsData, Signature, Value};
use cranelift_frontend::{FunctionBuilder, Variable};
use cranelift_module::{FuncId, Module};

use super::env::Env;
use crate::expr::{is_loop_relative, Arena, CmpOp, ExprId, Func, Index, Node, Var};
use crate::ir::TableInfo;
use crate::table::{Interp, TableData};

/// What a kernel does with its roots.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Mode {
    /// Root `k` of element `i` goes to `dst[k][i]`.
    Store,
    /// The one root summed over the elements in increasing order, from 0.0, goes to `dst[0][0]`.
    Accumulate,
    /// The roots but the last `n` as [`Mode::Store`] does, the last `n` each summed as
    /// [`Mode::Accumulate`] does into `dst[k][0]`: a loop's equations with the reductions fused
    /// into it ([`crate::fusion`]).
    StoreAndAccumulate(usize),
}

impl Mode {
    /// How many of `n_roots` roots are summed.
    fn n_accumulated(self, n_roots: usize) -> usize {
        match self {
            Mode::Store => 0,
            Mode::Accumulate => n_roots,
            Mode::StoreAndAccumulate(n) => n.min(n_roots),
        }
    }
}

/// Tables with at most this many knots are evaluated inline (a comparison per knot and a select
/// per coefficient and knot); larger ones call [`super::symbols::afc_jit_table`], whose binary
/// search costs less than the selects there.
pub(crate) const INLINE_TABLE_KNOTS: usize = 8;

/// The Rust functions a kernel may call, declared once per module.
pub(crate) struct Imports {
    pub f1: HashMap<&'static str, FuncId>,
    pub f2: HashMap<&'static str, FuncId>,
    pub powi: FuncId,
    pub table: FuncId,
}

/// An arithmetic instruction that [`Lower::arith`] shares.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Arith {
    Add,
    Mul,
    /// `1 / a` (the second operand is ignored).
    Recip,
}

/// Per-function state of the lowering.
struct Lower<'a, 'b, M: Module> {
    /// Whether each node of the kernel varies with the element.
    variant: HashMap<ExprId, bool>,
    b: FunctionBuilder<'a>,
    module: &'b mut M,
    imports: &'b Imports,
    refs: HashMap<FuncId, FuncRef>,
    arena: &'b Arena,
    tables: &'b [TableInfo],
    env: Value,
    n_loop: Value,
    /// Values of the nodes lowered so far.
    vals: HashMap<ExprId, Value>,
    /// Fields of the environment loaded in the preheader, by byte offset.
    fields: HashMap<i32, Value>,
    /// (base pointer, element count) of each array, loaded in the preheader: states by state
    /// index, parameter arrays by parameter index.
    state_arrays: HashMap<u32, (Value, Value)>,
    param_arrays: HashMap<u32, (Value, Value)>,
    /// `n_loop.max(1)`, for `LoopIndexAt`.
    n_loop_safe: Option<Value>,
    /// The wrapped element index of each (count, offset) in the current iteration.
    wrapped: HashMap<(Value, i32), Value>,
    /// The running element inside the loop body.
    i: Option<Value>,
    /// Whether the body being lowered is the interior one, where no index wraps.
    interior: bool,
    /// The conditions of the comparisons and logical operations lowered so far, by node.
    conds: HashMap<ExprId, Value>,
    /// The arithmetic instructions made so far, by operation and operands, so that a partial
    /// product or sum that several nodes share (`a*b` in `a*b*c` and `a*b*d`) is computed once,
    /// as LLVM's value numbering does for the generated code; `memo_outer` holds those made
    /// before the loops, which every loop body may use.
    memo: HashMap<(Arith, Value, Value), Value>,
    memo_outer: HashMap<(Arith, Value, Value), Value>,
    /// Sums and products that vary with the element but have two or more invariant operands:
    /// the invariant part, folded before the loop, and the varying operands.
    groups: HashMap<ExprId, (Value, Vec<ExprId>)>,
    /// The selects of the loop body lowered as a branch, and the nodes only their arms need.
    lazy: LazyArms,
}

fn flags() -> MemFlagsData {
    MemFlagsData::trusted()
}

/// The signature every kernel has: `(env, n_iter, n_loop, dst)`.
pub(crate) fn kernel_signature<M: Module>(module: &M) -> Signature {
    let ptr = module.target_config().pointer_type();
    let mut sig = module.make_signature();
    sig.params.push(AbiParam::new(ptr));
    sig.params.push(AbiParam::new(types::I64));
    sig.params.push(AbiParam::new(types::I64));
    sig.params.push(AbiParam::new(ptr));
    sig
}

/// Builds the body of a kernel into `b`, which holds a function of [`kernel_signature`].
pub(crate) fn build<M: Module>(
    b: FunctionBuilder<'_>,
    module: &mut M,
    imports: &Imports,
    arena: &Arena,
    tables: &[TableInfo],
    roots: &[ExprId],
    mode: Mode,
) {
    let mut b = b;
    let entry = b.create_block();
    b.append_block_params_for_function_params(entry);
    b.switch_to_block(entry);
    let params = b.block_params(entry).to_vec();
    let (env, n_iter, n_loop, dst) = (params[0], params[1], params[2], params[3]);
    let pre = b.create_block();
    let exit = b.create_block();
    b.ins().brif(n_iter, pre, &[], exit, &[]);
    b.switch_to_block(pre);

    let order = arena.topo_order(roots);
    let mut variant: HashMap<ExprId, bool> = HashMap::with_capacity(order.len());
    for &id in &order {
        let node = arena.node(id);
        let v = match node {
            Node::Var(v) => is_loop_relative(*v),
            _ => node.children().any(|c| variant.get(&c).copied().unwrap_or(false)),
        };
        variant.insert(id, v);
    }

    let mut l = Lower {
        variant: variant.clone(),
        b,
        module,
        imports,
        refs: HashMap::new(),
        arena,
        tables,
        env,
        n_loop,
        vals: HashMap::with_capacity(order.len()),
        fields: HashMap::new(),
        state_arrays: HashMap::new(),
        param_arrays: HashMap::new(),
        n_loop_safe: None,
        wrapped: HashMap::new(),
        i: None,
        interior: false,
        conds: HashMap::new(),
        memo: HashMap::new(),
        memo_outer: HashMap::new(),
        groups: HashMap::new(),
        lazy: LazyArms::default(),
    };
    // Everything the body reads from the environment is loaded here, before the loop.
    for &id in &order {
        if let Node::Table(t, ..) = arena.node(id) {
            if tables.get(*t as usize).is_some_and(|t| t.data.xs.len() > INLINE_TABLE_KNOTS) {
                l.ptr_field(std::mem::offset_of!(Env, tables));
            }
        }
        if let Node::Var(v) = arena.node(id) {
            match *v {
                Var::StateElem(s, _) => {
                    l.state_array(s);
                }
                Var::ParamElem(k, _) => {
                    l.param_array(k);
                }
                Var::LoopIndexAt(_) => {
                    l.loop_count();
                }
                _ => {}
            }
        }
    }
    for &id in order.iter().filter(|id| !variant[id]) {
        let v = l.node(id);
        l.vals.insert(id, v);
    }
    // As the Rust emitter does, the invariant operands of a varying sum or product are combined
    // once before the loop (`k * (x[i+1] - x[i]) / m` multiplies by `k / m`).
    let mut made: HashMap<(bool, Vec<ExprId>), Value> = HashMap::new();
    for &id in order.iter().filter(|id| variant[id]) {
        let (is_mul, ops) = match arena.node(id) {
            Node::Mul(v) => (true, v),
            Node::Add(v) => (false, v),
            _ => continue,
        };
        let (inv, var): (Vec<ExprId>, Vec<ExprId>) = ops.iter().partition(|c| !variant[*c]);
        if inv.len() < 2 || var.is_empty() {
            continue;
        }
        let key = (is_mul, inv);
        let v = match made.get(&key) {
            Some(v) => *v,
            None => {
                let v = if is_mul {
                    l.fold(&key.1, 1.0, |l, a, b| l.arith(Arith::Mul, a, b))
                } else {
                    l.fold(&key.1, 0.0, |l, a, b| l.arith(Arith::Add, a, b))
                };
                made.insert(key, v);
                v
            }
        };
        l.groups.insert(id, (v, var));
    }
    // As the emitter does, a value that the next element needs again (`T[i]` here is `T[i-1]`
    // there) is carried to it in a variable instead of being computed twice; its value at
    // element 0 is computed here.
    let carried: Vec<(ExprId, ExprId, Variable)> = carried_pairs(arena, &order, &variant)
        .into_iter()
        .map(|(prev, next)| (prev, next, l.b.declare_var(types::F64)))
        .collect();
    l.memo_outer = l.memo.clone();
    if !carried.is_empty() {
        let prevs: Vec<ExprId> = carried.iter().map(|c| c.0).collect();
        let first: Vec<ExprId> = arena.topo_order(&prevs).into_iter().filter(|id| variant[id]).collect();
        let zero = l.b.ins().iconst(types::I64, 0);
        l.lower_element(&first, &[], zero, false);
        for &(prev, _, var) in &carried {
            let v = l.vals[&prev];
            l.b.def_var(var, v);
        }
    }
    let body_nodes = body_nodes(arena, &order, &variant, roots, &carried);
    // Only the loop body branches: the carried values' first element above was lowered whole.
    l.lazy = lazy_arms(arena, &body_nodes, roots, &carried);
    let ptr = l.module.target_config().pointer_type();
    let dsts: Vec<Value> =
        (0..roots.len()).map(|k| l.b.ins().load(ptr, flags(), dst, (8 * k) as i32)).collect();
    let n_store = roots.len() - mode.n_accumulated(roots.len());
    // The elements where no loop-relative index wraps, `lo..hi`, run a body without the wrap
    // tests (the emitter's interior rows); those before and after it run the general body, one
    // copy for each side, so that the three loops follow each other and none is nested in
    // another (Cranelift hoists the invariant operations out of a loop only to the block before
    // it). The elements still run in increasing order, and both bodies compute the same values.
    let (lo, hi, wraps) = l.interior(&order, n_iter);
    let i_var: Variable = l.b.declare_var(types::I64);
    let acc_vars: Vec<Variable> = (n_store..roots.len()).map(|_| l.b.declare_var(types::F64)).collect();
    let zero_i = l.b.ins().iconst(types::I64, 0);
    l.b.def_var(i_var, zero_i);
    let zero_f = l.b.ins().f64const(0.0);
    for &acc in &acc_vars {
        l.b.def_var(acc, zero_f);
    }
    let done = l.b.create_block();
    let segments: &[(Value, bool)] =
        if wraps { &[(lo, false), (hi, true), (n_iter, false)] } else { &[(n_iter, true)] };
    for &(end, interior) in segments {
        let check = l.b.create_block();
        let body = l.b.create_block();
        let next = l.b.create_block();
        l.b.ins().jump(check, &[]);
        l.b.switch_to_block(check);
        let i = l.b.use_var(i_var);
        let more = l.b.ins().icmp(IntCC::SignedLessThan, i, end);
        l.b.ins().brif(more, body, &[], next, &[]);
        l.b.switch_to_block(body);
        l.element_body(&body_nodes, &carried, roots, n_store, &dsts, i_var, &acc_vars, interior);
        l.b.ins().jump(check, &[]);
        l.b.switch_to_block(next);
    }
    l.b.ins().jump(done, &[]);

    l.b.switch_to_block(done);
    for (&acc, &at) in acc_vars.iter().zip(&dsts[n_store..]) {
        let acc = l.b.use_var(acc);
        l.b.ins().store(flags(), acc, at, 0);
    }
    l.b.ins().jump(exit, &[]);
    l.b.switch_to_block(exit);
    l.b.ins().return_(&[]);
    l.b.seal_all_blocks();
    let config = l.module.target_config();
    l.b.finalize(config);
}

/// Pairs `(e, e')` of varying nodes of `order` where `e'` is `e` with every loop-relative index
/// one further on (`x[i+1]` for `x[i]`), so that the value of `e` at element `i + 1` is that of
/// `e'` at element `i`: the same operations on the same values. Only structurally identical
/// nodes pair (the same operands in the same order), so a carried value is bit for bit the one
/// the interpreter computes; only the outermost such nodes (their parts are carried with them),
/// and no node that reads the unwrapped loop index.
fn carried_pairs(arena: &Arena, order: &[ExprId], variant: &HashMap<ExprId, bool>) -> Vec<(ExprId, ExprId)> {
    let index: HashMap<&Node, ExprId> = order.iter().map(|&id| (arena.node(id), id)).collect();
    let mut shifted: HashMap<ExprId, ExprId> = HashMap::new();
    for &id in order {
        if !variant[&id] {
            continue;
        }
        let node = arena.node(id);
        let s = match node {
            Node::Var(v) => {
                let next = match *v {
                    Var::StateElem(s, Index::Loop(k)) => Some(Var::StateElem(s, Index::Loop(k + 1))),
                    Var::ParamElem(p, Index::Loop(k)) => Some(Var::ParamElem(p, Index::Loop(k + 1))),
                    Var::LoopIndexAt(k) => Some(Var::LoopIndexAt(k + 1)),
                    _ => None,
                };
                next.and_then(|v| index.get(&Node::Var(v)).copied())
            }
            _ => {
                let kids: Option<Vec<ExprId>> = node
                    .children()
                    .map(|c| if variant[&c] { shifted.get(&c).copied() } else { Some(c) })
                    .collect();
                kids.and_then(|kids| index.get(&with_children(node, &kids)).copied())
            }
        };
        if let Some(s) = s {
            shifted.insert(id, s);
        }
    }
    let mut pairs = Vec::new();
    let mut covered: HashSet<ExprId> = HashSet::new();
    for &id in order.iter().rev() {
        if covered.contains(&id) || matches!(arena.node(id), Node::Var(_) | Node::Const(_)) {
            continue;
        }
        if let Some(&next) = shifted.get(&id) {
            pairs.push((id, next));
            covered.extend(arena.topo_order(&[id]));
        }
    }
    pairs
}

/// `node` with its operands replaced by `kids` (same count and order), not interned.
fn with_children(node: &Node, kids: &[ExprId]) -> Node {
    let k = |i: usize| kids[i];
    match node {
        Node::Const(_) | Node::Var(_) => node.clone(),
        Node::Add(_) => Node::Add(kids.to_vec()),
        Node::Mul(_) => Node::Mul(kids.to_vec()),
        Node::Func(f, _) => Node::Func(*f, kids.to_vec()),
        Node::Pow(..) => Node::Pow(k(0), k(1)),
        Node::Table(t, o, _) => Node::Table(*t, *o, k(0)),
        Node::Cmp(op, ..) => Node::Cmp(*op, k(0), k(1)),
        Node::And(..) => Node::And(k(0), k(1)),
        Node::Or(..) => Node::Or(k(0), k(1)),
        Node::Not(_) => Node::Not(k(0)),
        Node::Select(..) => Node::Select(k(0), k(1), k(2)),
    }
}

/// The selects of a loop body that branch instead of computing both arms and selecting, as the
/// generated Rust's `if` lets LLVM do: an element outside both sprocket wraps skips the tooth
/// forces, a chain without snaking skips that force's test. A node belongs to an arm (its `home`)
/// when every use of it that a root or a carried value needs goes through that arm, and to the
/// innermost such arm (arms nest: the sets are nested or disjoint). A select branches when one of
/// its arms computes at least [`LAZY_MIN_NODES`] nodes of its own or calls a function. The values
/// are the same either way: the same operations on the same operands.
#[derive(Default)]
struct LazyArms {
    home: HashMap<ExprId, (ExprId, bool)>,
    selects: HashSet<ExprId>,
}

/// Below this many nodes of its own an arm is cheaper computed than branched around (a
/// mispredicted branch costs about as much as a dozen arithmetic instructions).
const LAZY_MIN_NODES: usize = 4;

/// The caches of [`Lower`] that an arm of a branching select may add to.
struct Caches {
    fields: HashMap<i32, Value>,
    state_arrays: HashMap<u32, (Value, Value)>,
    param_arrays: HashMap<u32, (Value, Value)>,
    n_loop_safe: Option<Value>,
    wrapped: HashMap<(Value, i32), Value>,
    conds: HashMap<ExprId, Value>,
    memo: HashMap<(Arith, Value, Value), Value>,
}

/// The [`LazyArms`] of a loop body `nodes` (see [`body_nodes`]) with these roots and carried
/// values.
fn lazy_arms(
    arena: &Arena,
    nodes: &[ExprId],
    roots: &[ExprId],
    carried: &[(ExprId, ExprId, Variable)],
) -> LazyArms {
    let in_body: HashSet<ExprId> = nodes.iter().copied().collect();
    let prevs: HashSet<ExprId> = carried.iter().map(|c| c.0).collect();
    let demand: Vec<ExprId> = roots.iter().copied().chain(carried.iter().map(|c| c.1)).collect();
    // The operands through which a node's value is computed (a carried node has none here).
    let operands = |e: ExprId| -> Vec<ExprId> {
        if prevs.contains(&e) {
            Vec::new()
        } else {
            arena.node(e).children().collect()
        }
    };
    let mut arms: Vec<(ExprId, bool, HashSet<ExprId>)> = Vec::new();
    for &s in nodes {
        let Node::Select(_, a, b) = *arena.node(s) else { continue };
        if prevs.contains(&s) {
            continue;
        }
        let mut own_arms = Vec::new();
        for (arm, x) in [(true, a), (false, b)] {
            // What the demand reaches without this arm of this select...
            let mut reached: HashSet<ExprId> = HashSet::new();
            let mut stack = demand.clone();
            while let Some(e) = stack.pop() {
                if !in_body.contains(&e) || !reached.insert(e) {
                    continue;
                }
                if e == s {
                    if let Node::Select(c, a2, b2) = *arena.node(e) {
                        stack.push(c);
                        stack.push(if arm { b2 } else { a2 });
                    }
                } else {
                    stack.extend(operands(e));
                }
            }
            // ...and what only the arm reaches.
            let mut own: HashSet<ExprId> = HashSet::new();
            let mut stack = vec![x];
            while let Some(e) = stack.pop() {
                if !in_body.contains(&e) || reached.contains(&e) || !own.insert(e) {
                    continue;
                }
                stack.extend(operands(e));
            }
            own_arms.push((arm, own));
        }
        let worth = own_arms
            .iter()
            .any(|(_, own)| own.len() >= LAZY_MIN_NODES || own.iter().any(|&e| is_call(arena, e)));
        if worth {
            arms.extend(own_arms.into_iter().map(|(arm, own)| (s, arm, own)));
        }
    }
    let mut lazy = LazyArms::default();
    arms.sort_by_key(|(_, _, own)| own.len());
    for (s, arm, own) in arms {
        lazy.selects.insert(s);
        for e in own {
            lazy.home.entry(e).or_insert((s, arm));
        }
    }
    lazy
}

/// The varying nodes of `order` that the loop body computes: those the roots and the carried
/// successors need, where a carried node comes from its variable (its parts are not needed for
/// it).
fn body_nodes(
    arena: &Arena,
    order: &[ExprId],
    variant: &HashMap<ExprId, bool>,
    roots: &[ExprId],
    carried: &[(ExprId, ExprId, Variable)],
) -> Vec<ExprId> {
    let prevs: HashSet<ExprId> = carried.iter().map(|c| c.0).collect();
    let mut needed: HashSet<ExprId> = HashSet::new();
    let mut stack: Vec<ExprId> = roots.iter().copied().chain(carried.iter().map(|c| c.1)).collect();
    while let Some(id) = stack.pop() {
        if !variant[&id] || !needed.insert(id) || prevs.contains(&id) {
            continue;
        }
        stack.extend(arena.node(id).children());
    }
    let nodes: Vec<ExprId> = order.iter().copied().filter(|id| needed.contains(id)).collect();
    // The calls first, with what they need: every floating-point register is caller-saved, so
    // a value computed before a call and used after it is spilled around it. The order stays
    // topological (the rest keeps its order, and what it needs is before it), and each node is
    // computed from the same operands, so the values do not change.
    let calls: Vec<ExprId> = nodes.iter().copied().filter(|&id| is_call(arena, id)).collect();
    let first: Vec<ExprId> = arena.topo_order(&calls).into_iter().filter(|id| needed.contains(id)).collect();
    let early: HashSet<ExprId> = first.iter().copied().collect();
    first.into_iter().chain(nodes.into_iter().filter(|id| !early.contains(id))).collect()
}

/// Whether the lowering of node `id` calls a Rust function (see [`Lower::node`] and
/// [`Lower::pow`]).
fn is_call(arena: &Arena, id: ExprId) -> bool {
    match arena.node(id) {
        Node::Func(f, _) => {
            !matches!(f, Func::Sqrt | Func::Abs | Func::Min | Func::Max | Func::Floor | Func::Sign)
        }
        Node::Table(..) => true,
        Node::Pow(_, e) => match arena.as_const(*e) {
            Some(k) => !(k == 0.5 || k == -0.5 || (k.fract() == 0.0 && k.abs() <= 64.0)),
            None => true,
        },
        _ => false,
    }
}

impl<M: Module> Lower<'_, '_, M> {
    /// The elements `lo..hi` (`lo <= hi <= n_iter`, signed) where every loop-relative index of
    /// `order` is in range without wrapping: `0 <= i + k < n` for each array of `n` elements read
    /// at offset `k` (and for `LoopIndexAt(k)` with the loop's size); and whether there is any
    /// such index (else every element is interior).
    fn interior(&mut self, order: &[ExprId], n_iter: Value) -> (Value, Value, bool) {
        let mut lo: i64 = 0;
        let mut hi = n_iter;
        let mut seen: HashMap<(Value, i32), ()> = HashMap::new();
        for &id in order {
            let (n, k) = match self.arena.node(id) {
                Node::Var(Var::StateElem(s, Index::Loop(k))) => (self.state_array(*s).1, *k),
                Node::Var(Var::ParamElem(p, Index::Loop(k))) => (self.param_array(*p).1, *k),
                Node::Var(Var::LoopIndexAt(k)) => (self.loop_count(), *k),
                _ => continue,
            };
            if seen.insert((n, k), ()).is_some() {
                continue;
            }
            lo = lo.max(-(k as i64));
            let bound = self.b.ins().iadd_imm_s(n, -(k as i64));
            hi = self.b.ins().smin(hi, bound);
        }
        let lo = self.b.ins().iconst(types::I64, lo);
        let lo = self.b.ins().smin(lo, n_iter);
        let hi = self.b.ins().smax(hi, lo);
        (lo, hi, !seen.is_empty())
    }

    /// The varying `nodes` (in order) at element `i`, the carried ones (`carried`: node, its
    /// successor, variable) from their variables. `interior`: no index wraps here.
    fn lower_element(
        &mut self,
        nodes: &[ExprId],
        carried: &[(ExprId, ExprId, Variable)],
        i: Value,
        interior: bool,
    ) {
        // What an earlier loop body computed does not dominate this one.
        self.memo.clone_from(&self.memo_outer);
        self.i = Some(i);
        self.interior = interior;
        self.wrapped.clear();
        self.lower_list(nodes, carried, None);
    }

    /// Lowers the nodes of `nodes` whose home is `home` (`None`: the body itself; otherwise an arm
    /// of a branching select, see [`LazyArms`]), in their order.
    fn lower_list(
        &mut self,
        nodes: &[ExprId],
        carried: &[(ExprId, ExprId, Variable)],
        home: Option<(ExprId, bool)>,
    ) {
        for &id in nodes {
            if self.lazy.home.get(&id).copied() != home {
                continue;
            }
            let v = match carried.iter().find(|c| c.0 == id) {
                Some(&(_, _, var)) => {
                    self.conds.remove(&id);
                    self.b.use_var(var)
                }
                None => match *self.arena.node(id) {
                    Node::Select(c, a, b) if self.lazy.selects.contains(&id) => {
                        self.branch_select(id, (c, a, b), nodes, carried)
                    }
                    _ => self.node(id),
                },
            };
            self.vals.insert(id, v);
        }
    }

    /// A select whose arms compute enough of their own to be worth a branch: the condition, then
    /// each arm's own nodes in a block of its own, joined with the arm's value. What an arm
    /// computes or loads does not dominate the code after the join, so the caches of values are
    /// those from before the branch again after each arm.
    fn branch_select(
        &mut self,
        id: ExprId,
        (c, a, b): (ExprId, ExprId, ExprId),
        nodes: &[ExprId],
        carried: &[(ExprId, ExprId, Variable)],
    ) -> Value {
        let cond = self.truth(c);
        let (then_block, else_block, join) =
            (self.b.create_block(), self.b.create_block(), self.b.create_block());
        self.b.append_block_param(join, types::F64);
        self.b.ins().brif(cond, then_block, &[], else_block, &[]);
        for (block, arm, x) in [(then_block, true, a), (else_block, false, b)] {
            self.b.switch_to_block(block);
            let saved = self.caches();
            self.lower_list(nodes, carried, Some((id, arm)));
            let v = self.val(x);
            self.b.ins().jump(join, &[v.into()]);
            self.restore(saved);
        }
        self.b.switch_to_block(join);
        self.b.block_params(join)[0]
    }

    fn caches(&self) -> Caches {
        Caches {
            fields: self.fields.clone(),
            state_arrays: self.state_arrays.clone(),
            param_arrays: self.param_arrays.clone(),
            n_loop_safe: self.n_loop_safe,
            wrapped: self.wrapped.clone(),
            conds: self.conds.clone(),
            memo: self.memo.clone(),
        }
    }

    fn restore(&mut self, c: Caches) {
        self.fields = c.fields;
        self.state_arrays = c.state_arrays;
        self.param_arrays = c.param_arrays;
        self.n_loop_safe = c.n_loop_safe;
        self.wrapped = c.wrapped;
        self.conds = c.conds;
        self.memo = c.memo;
    }

    /// One element's evaluation at the running `i_var`: the varying nodes, the first `n_store` roots
    /// stored and the rest added to `acc_vars`, the carried values passed on, and `i_var` advanced.
    #[allow(clippy::too_many_arguments)]
    fn element_body(
        &mut self,
        nodes: &[ExprId],
        carried: &[(ExprId, ExprId, Variable)],
        roots: &[ExprId],
        n_store: usize,
        dsts: &[Value],
        i_var: Variable,
        acc_vars: &[Variable],
        interior: bool,
    ) {
        let i = self.b.use_var(i_var);
        self.lower_element(nodes, carried, i, interior);
        for &(_, next, var) in carried {
            let v = self.vals[&next];
            self.b.def_var(var, v);
        }
        if n_store > 0 {
            let byte = self.b.ins().ishl_imm_u(i, 3);
            for (k, r) in roots[..n_store].iter().enumerate() {
                let v = self.vals[r];
                let at = self.b.ins().iadd(dsts[k], byte);
                self.b.ins().store(flags(), v, at, 0);
            }
        }
        for (&acc_var, r) in acc_vars.iter().zip(&roots[n_store..]) {
            let acc = self.b.use_var(acc_var);
            let v = self.vals[r];
            let acc = self.b.ins().fadd(acc, v);
            self.b.def_var(acc_var, acc);
        }
        let next = self.b.ins().iadd_imm_s(i, 1);
        self.b.def_var(i_var, next);
    }

    fn field(&mut self, offset: usize, ty: types::Type) -> Value {
        let offset = offset as i32;
        if let Some(v) = self.fields.get(&offset) {
            return *v;
        }
        let v = self.b.ins().load(ty, flags(), self.env, offset);
        self.fields.insert(offset, v);
        v
    }

    fn ptr_field(&mut self, offset: usize) -> Value {
        let ptr = self.module.target_config().pointer_type();
        self.field(offset, ptr)
    }

    fn f64_at(&mut self, base: Value, index: i64) -> Value {
        self.b.ins().load(types::F64, flags(), base, (8 * index) as i32)
    }

    fn call(&mut self, id: FuncId, args: &[Value]) -> Value {
        let r = match self.refs.get(&id) {
            Some(r) => *r,
            None => {
                let r = self.module.declare_func_in_func(id, self.b.func);
                self.refs.insert(id, r);
                r
            }
        };
        let inst = self.b.ins().call(r, args);
        self.b.inst_results(inst)[0]
    }

    /// An array's base pointer and element count, safe to index for an empty array: then the
    /// base is the environment's NaN and the count 1 (the interpreter reads NaN from an empty
    /// parameter array).
    fn guarded(&mut self, base: Value, n: Value) -> (Value, Value) {
        let nan = self.b.ins().iadd_imm_s(self.env, std::mem::offset_of!(Env, nan) as i64);
        let empty = self.b.ins().icmp_imm_s(IntCC::Equal, n, 0);
        let base = self.b.ins().select(empty, nan, base);
        let one = self.b.ins().iconst(types::I64, 1);
        let n = self.b.ins().select(empty, one, n);
        (base, n)
    }

    fn state_array(&mut self, s: u32) -> (Value, Value) {
        if let Some(a) = self.state_arrays.get(&s) {
            return *a;
        }
        let x = self.ptr_field(std::mem::offset_of!(Env, x));
        let offsets = self.ptr_field(std::mem::offset_of!(Env, offsets));
        let sizes = self.ptr_field(std::mem::offset_of!(Env, sizes));
        let off = self.b.ins().load(types::I64, flags(), offsets, (8 * s) as i32);
        let n = self.b.ins().load(types::I64, flags(), sizes, (8 * s) as i32);
        let byte = self.b.ins().ishl_imm_u(off, 3);
        let base = self.b.ins().iadd(x, byte);
        let a = self.guarded(base, n);
        self.state_arrays.insert(s, a);
        a
    }

    fn param_array(&mut self, k: u32) -> (Value, Value) {
        if let Some(a) = self.param_arrays.get(&k) {
            return *a;
        }
        let arrays = self.ptr_field(std::mem::offset_of!(Env, arrays));
        let slot = (16 * k) as i32;
        let ptr = self.module.target_config().pointer_type();
        let base = self.b.ins().load(ptr, flags(), arrays, slot);
        let n = self.b.ins().load(types::I64, flags(), arrays, slot + 8);
        let a = self.guarded(base, n);
        self.param_arrays.insert(k, a);
        a
    }

    fn loop_count(&mut self) -> Value {
        if let Some(v) = self.n_loop_safe {
            return v;
        }
        let one = self.b.ins().iconst(types::I64, 1);
        let small = self.b.ins().icmp_imm_s(IntCC::Equal, self.n_loop, 0);
        let v = self.b.ins().select(small, one, self.n_loop);
        self.n_loop_safe = Some(v);
        v
    }

    /// `j.rem_euclid(n)` for `n > 0`.
    fn rem_euclid(&mut self, j: Value, n: Value) -> Value {
        let r = self.b.ins().srem(j, n);
        let neg = self.b.ins().icmp_imm_s(IntCC::SignedLessThan, r, 0);
        let up = self.b.ins().iadd(r, n);
        self.b.ins().select(neg, up, r)
    }

    /// `(i + k).rem_euclid(n)` inside the loop body: a compare in the usual case that `i + k` is
    /// already in range, the division only when it is not.
    fn wrap(&mut self, n: Value, k: i32) -> Value {
        let i = self.i.expect("loop-relative index outside the loop body");
        if let Some(v) = self.wrapped.get(&(n, k)) {
            return *v;
        }
        let j = if k == 0 { i } else { self.b.ins().iadd_imm_s(i, k as i64) };
        if self.interior {
            self.wrapped.insert((n, k), j);
            return j;
        }
        let ok = self.b.ins().icmp(IntCC::UnsignedLessThan, j, n);
        let slow: Block = self.b.create_block();
        let cont: Block = self.b.create_block();
        self.b.append_block_param(cont, types::I64);
        self.b.ins().brif(ok, cont, &[j.into()], slow, &[]);
        self.b.switch_to_block(slow);
        let r = self.rem_euclid(j, n);
        self.b.ins().jump(cont, &[r.into()]);
        self.b.switch_to_block(cont);
        let v = self.b.block_params(cont)[0];
        self.wrapped.insert((n, k), v);
        v
    }

    /// The 0-based element of `idx` in an array of `n` elements (`n > 0`).
    fn element(&mut self, idx: Index, n: Value) -> Value {
        match idx {
            Index::Loop(k) => self.wrap(n, k),
            Index::Const(c) => {
                let j = self.b.ins().iconst(types::I64, c - 1);
                self.rem_euclid(j, n)
            }
            Index::End(o) => {
                let j = self.b.ins().iadd_imm_s(n, o - 1);
                self.rem_euclid(j, n)
            }
        }
    }

    fn load_elem(&mut self, base: Value, n: Value, idx: Index) -> Value {
        let e = self.element(idx, n);
        let byte = self.b.ins().ishl_imm_u(e, 3);
        let at = self.b.ins().iadd(base, byte);
        self.b.ins().load(types::F64, flags(), at, 0)
    }

    fn var(&mut self, v: Var) -> Value {
        match v {
            Var::Time => self.field(std::mem::offset_of!(Env, t), types::F64),
            Var::Param(k) => {
                let p = self.ptr_field(std::mem::offset_of!(Env, scalars));
                self.f64_at(p, k as i64)
            }
            Var::ParamElem(k, idx) => {
                let (base, n) = self.param_array(k);
                self.load_elem(base, n, idx)
            }
            Var::Input(k) => {
                let p = self.ptr_field(std::mem::offset_of!(Env, u));
                self.f64_at(p, k as i64)
            }
            Var::State(s) => {
                let x = self.ptr_field(std::mem::offset_of!(Env, x));
                let offsets = self.ptr_field(std::mem::offset_of!(Env, offsets));
                let off = self.b.ins().load(types::I64, flags(), offsets, (8 * s) as i32);
                let byte = self.b.ins().ishl_imm_u(off, 3);
                let at = self.b.ins().iadd(x, byte);
                self.b.ins().load(types::F64, flags(), at, 0)
            }
            Var::StateElem(s, idx) => {
                let (base, n) = self.state_array(s);
                self.load_elem(base, n, idx)
            }
            Var::LoopIndex => {
                let i = self.i.expect("loop index outside the loop body");
                let one = self.b.ins().iadd_imm_s(i, 1);
                self.b.ins().fcvt_from_sint(types::F64, one)
            }
            Var::LoopIndexAt(k) => {
                let n = self.loop_count();
                let e = self.wrap(n, k);
                let one = self.b.ins().iadd_imm_s(e, 1);
                self.b.ins().fcvt_from_sint(types::F64, one)
            }
            Var::Sym(_) => self.b.ins().f64const(f64::NAN),
            Var::Discrete(d) => {
                let p = self.ptr_field(std::mem::offset_of!(Env, discretes));
                self.f64_at(p, d as i64)
            }
            Var::Sum(k) => {
                let p = self.ptr_field(std::mem::offset_of!(Env, sums));
                self.f64_at(p, k as i64)
            }
        }
    }

    /// `a + b`, `a * b` or `1 / a`, made once for the same operands.
    fn arith(&mut self, op: Arith, a: Value, b: Value) -> Value {
        if let Some(v) = self.memo.get(&(op, a, b)) {
            return *v;
        }
        let v = match op {
            Arith::Add => self.b.ins().fadd(a, b),
            Arith::Mul => self.b.ins().fmul(a, b),
            Arith::Recip => {
                let one = self.b.ins().f64const(1.0);
                self.b.ins().fdiv(one, a)
            }
        };
        self.memo.insert((op, a, b), v);
        v
    }

    /// Whether node `id` is a constant that is not NaN.
    fn is_number(&self, id: ExprId) -> bool {
        self.arena.as_const(id).is_some_and(|v| !v.is_nan())
    }

    /// `f64::min(a, b)` (`is_min`) or `f64::max(a, b)` as LLVM compiles them for the generated
    /// code: `minsd`/`maxsd` of `(b, a)`, which gives `a` when the operands are equal or `b` is
    /// NaN, then `b` when `a` is NaN; one instruction when an operand is known not to be NaN
    /// (`a_number`, `b_number`). A call to the Rust function would cost the spill of every live
    /// floating-point register (all are caller-saved).
    fn min_max(&mut self, is_min: bool, a: Value, a_number: bool, b: Value, b_number: bool) -> Value {
        let lt = |l: &mut Self, x: Value, y: Value| l.b.ins().fcmp(FloatCC::LessThan, x, y);
        if b_number && !a_number {
            // `minsd a, b` / `maxsd a, b`: `b` when `a` is NaN.
            let c = if is_min { lt(self, a, b) } else { lt(self, b, a) };
            return self.b.ins().select(c, a, b);
        }
        // `select(b < a, b, a)` is `minsd b, a`; `select(a < b, b, a)` is `maxsd b, a`.
        let c = if is_min { lt(self, b, a) } else { lt(self, a, b) };
        let r = self.b.ins().select(c, b, a);
        if a_number {
            return r;
        }
        let a_nan = self.b.ins().fcmp(FloatCC::Unordered, a, a);
        self.b.ins().select(a_nan, b, r)
    }

    /// [`afc_runtime::sign`]: 1 above zero, -1 below, 0 at zero and for NaN.
    /// The derivative of order `order` of a small table at `x`, inline: the operations of
    /// [`crate::table::eval_table`] in its order, with the segment's constants chosen by selects
    /// (segment `k` holds when `x >= xs[k]`, the last such knot winning) instead of a search, so
    /// that the value is the function's to the last bit.
    fn table_inline(&mut self, t: &TableData, order: u8, x: Value) -> Value {
        let (xs, ys, ds) = (&t.xs, &t.ys, &t.ds);
        let n = xs.len();
        let pchip = t.interp == Interp::Pchip;
        let secant = |k: usize| (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]);
        let at_or_after: Vec<Value> =
            (1..n - 1).map(|k| self.knot_test(FloatCC::GreaterThanOrEqual, x, xs[k])).collect();
        let segments = 0..n - 1;
        let per_segment = |f: &dyn Fn(usize) -> f64| segments.clone().map(f).collect::<Vec<f64>>();
        let inside = match (pchip, order) {
            (false, 0) => {
                let x0 = self.pick(&at_or_after, &per_segment(&|k| xs[k]));
                let y0 = self.pick(&at_or_after, &per_segment(&|k| ys[k]));
                let m = self.pick(&at_or_after, &per_segment(&secant));
                let s = self.b.ins().fsub(x, x0);
                let ms = self.b.ins().fmul(m, s);
                self.b.ins().fadd(y0, ms)
            }
            (false, 1) => self.pick(&at_or_after, &per_segment(&secant)),
            (true, 0..=3) => {
                let (c2, c3): (Vec<f64>, Vec<f64>) =
                    segments.clone().map(|k| afc_runtime::pchip_segment(xs, ys, ds, k)).unzip();
                let (c2, c3) = (self.pick(&at_or_after, &c2), self.pick(&at_or_after, &c3));
                let x0 = self.pick(&at_or_after, &per_segment(&|k| xs[k]));
                let y0 = self.pick(&at_or_after, &per_segment(&|k| ys[k]));
                let d0 = self.pick(&at_or_after, &per_segment(&|k| ds[k]));
                let s = self.b.ins().fsub(x, x0);
                self.hermite(order, s, y0, d0, c2, c3)
            }
            _ => self.b.ins().f64const(0.0),
        };
        // Outside the knots: linear extrapolation with the end slope.
        let (d_left, d_right) = if pchip { (ds[0], ds[n - 1]) } else { (secant(0), secant(n - 2)) };
        let below = self.knot_test(FloatCC::LessThan, x, xs[0]);
        let above = self.knot_test(FloatCC::GreaterThan, x, xs[n - 1]);
        let end = |l: &mut Self, left: f64, right: f64| l.pick(&[above], &[left, right]);
        let outside_value = match order {
            0 => {
                let x0 = end(self, xs[0], xs[n - 1]);
                let y0 = end(self, ys[0], ys[n - 1]);
                let d0 = end(self, d_left, d_right);
                let dx = self.b.ins().fsub(x, x0);
                let t = self.b.ins().fmul(d0, dx);
                self.b.ins().fadd(y0, t)
            }
            1 => end(self, d_left, d_right),
            _ => self.b.ins().f64const(0.0),
        };
        let b = &mut self.b;
        let outside = b.ins().bor(below, above);
        let r = b.ins().select(outside, outside_value, inside);
        let nan = b.ins().fcmp(FloatCC::Unordered, x, x);
        let nan_value = b.ins().f64const(f64::NAN);
        b.ins().select(nan, nan_value, r)
    }

    /// `x cc knot`, for the segment tests of an inline table.
    fn knot_test(&mut self, cc: FloatCC, x: Value, knot: f64) -> Value {
        let knot = self.b.ins().f64const(knot);
        self.b.ins().fcmp(cc, x, knot)
    }

    /// `v[k]` for the last `k` whose test `tests[k - 1]` holds (`v[0]` when none does); the tests
    /// are of increasing knots, so one that holds implies the ones before it. A constant equal to
    /// its predecessor needs no select.
    fn pick(&mut self, tests: &[Value], v: &[f64]) -> Value {
        let mut r = self.b.ins().f64const(v[0]);
        for (k, c) in tests.iter().enumerate() {
            if v[k + 1].to_bits() != v[k].to_bits() {
                let vk = self.b.ins().f64const(v[k + 1]);
                r = self.b.ins().select(*c, vk, r);
            }
        }
        r
    }

    /// The derivative of order `order` (0 to 3) of the cubic `y0 + d0*s + c2*s^2 + c3*s^3`, in
    /// the operations and order of `eval_table`.
    fn hermite(&mut self, order: u8, s: Value, y0: Value, d0: Value, c2: Value, c3: Value) -> Value {
        let b = &mut self.b;
        match order {
            // ys[k] + s*(d0 + s*(c2 + s*c3))
            0 => {
                let t = b.ins().fmul(s, c3);
                let t = b.ins().fadd(c2, t);
                let t = b.ins().fmul(s, t);
                let t = b.ins().fadd(d0, t);
                let t = b.ins().fmul(s, t);
                b.ins().fadd(y0, t)
            }
            // d0 + s*(2*c2 + 3*c3*s)
            1 => {
                let (two, three) = (b.ins().f64const(2.0), b.ins().f64const(3.0));
                let a = b.ins().fmul(two, c2);
                let t = b.ins().fmul(three, c3);
                let t = b.ins().fmul(t, s);
                let t = b.ins().fadd(a, t);
                let t = b.ins().fmul(s, t);
                b.ins().fadd(d0, t)
            }
            // 2*c2 + 6*c3*s
            2 => {
                let (two, six) = (b.ins().f64const(2.0), b.ins().f64const(6.0));
                let a = b.ins().fmul(two, c2);
                let t = b.ins().fmul(six, c3);
                let t = b.ins().fmul(t, s);
                b.ins().fadd(a, t)
            }
            // 6*c3
            _ => {
                let six = b.ins().f64const(6.0);
                b.ins().fmul(six, c3)
            }
        }
    }

    fn sign(&mut self, a: Value) -> Value {
        let zero = self.b.ins().f64const(0.0);
        let one = self.b.ins().f64const(1.0);
        let minus = self.b.ins().f64const(-1.0);
        let pos = self.b.ins().fcmp(FloatCC::GreaterThan, a, zero);
        let neg = self.b.ins().fcmp(FloatCC::LessThan, a, zero);
        let r = self.b.ins().select(neg, minus, zero);
        self.b.ins().select(pos, one, r)
    }

    /// The value of operand `id` for the node being lowered. Inside a loop body, a parameter,
    /// input, discrete variable, sum or constant is read again where it is used rather than
    /// kept from before the loop: the read is no dearer than the reload of a spilled register
    /// (there are many more invariants than registers), Cranelift folds it into the instruction
    /// that uses it, and the registers stay free for the element's own values.
    fn val(&mut self, id: ExprId) -> Value {
        if self.i.is_some() && !self.variant_now(id) {
            match self.arena.node(id) {
                Node::Const(bits) => return self.b.ins().f64const(f64::from_bits(*bits)),
                Node::Var(
                    v @ (Var::Param(_) | Var::Input(_) | Var::Discrete(_) | Var::Sum(_) | Var::Time),
                ) => {
                    return self.var(*v);
                }
                _ => {}
            }
        }
        self.vals[&id]
    }

    /// Whether node `id` varies with the element.
    fn variant_now(&self, id: ExprId) -> bool {
        self.variant.get(&id).copied().unwrap_or(false)
    }

    /// Whether node `id` is true (not 0.0): the condition it was computed from if it is a
    /// comparison or a logical operation, without going through its 1.0 or 0.0.
    fn truth(&mut self, id: ExprId) -> Value {
        if let Some(c) = self.conds.get(&id) {
            return *c;
        }
        let v = self.val(id);
        let zero = self.b.ins().f64const(0.0);
        self.b.ins().fcmp(FloatCC::NotEqual, v, zero)
    }

    /// The value of the condition `c` (1 or 0 in an `i8`) of node `id`: 1.0 or 0.0, the
    /// condition remembered for [`Lower::truth`].
    fn bool_f64(&mut self, id: ExprId, c: Value) -> Value {
        self.conds.insert(id, c);
        let one = self.b.ins().f64const(1.0);
        let zero = self.b.ins().f64const(0.0);
        self.b.ins().select(c, one, zero)
    }

    /// `b^k` for an integer `k`, by the repeated squaring of `f64::powi` (compiler-rt's
    /// `__powidf2`), operation for operation, so the value is the same.
    fn powi_inline(&mut self, base: Value, k: i64) -> Value {
        let mut n = k.unsigned_abs();
        let mut a = base;
        let mut r: Option<Value> = None;
        loop {
            if n & 1 == 1 {
                r = Some(match r {
                    None => a,
                    Some(r) => self.arith(Arith::Mul, r, a),
                });
            }
            n >>= 1;
            if n == 0 {
                break;
            }
            a = self.arith(Arith::Mul, a, a);
        }
        let r = r.unwrap_or_else(|| self.b.ins().f64const(1.0));
        if k < 0 {
            self.arith(Arith::Recip, r, r)
        } else {
            r
        }
    }

    fn pow(&mut self, a: ExprId, e: ExprId) -> Value {
        let base = self.val(a);
        if let Node::Const(bits) = self.arena.node(e) {
            let k = f64::from_bits(*bits);
            // The cases of `pow_f64`, decided here once instead of at every evaluation.
            return if k == 0.5 {
                self.b.ins().sqrt(base)
            } else if k == -0.5 {
                let s = self.b.ins().sqrt(base);
                self.arith(Arith::Recip, s, s)
            } else if k == 1.0 {
                base
            } else if k == 2.0 {
                self.arith(Arith::Mul, base, base)
            } else if k.fract() == 0.0 && k.abs() <= 64.0 {
                self.powi_inline(base, k as i64)
            } else if k.fract() == 0.0 && k.abs() < 1e6 {
                let kk = self.b.ins().iconst(types::I32, k as i64);
                self.call(self.imports.powi, &[base, kk])
            } else {
                let kv = self.val(e);
                self.call(self.imports.f2["powf"], &[base, kv])
            };
        }
        let ev = self.val(e);
        self.call(self.imports.f2["pow"], &[base, ev])
    }

    fn fold(&mut self, ops: &[ExprId], empty: f64, op: fn(&mut Self, Value, Value) -> Value) -> Value {
        match ops.split_first() {
            Some((first, rest)) => {
                let mut acc = self.val(*first);
                for r in rest {
                    let v = self.val(*r);
                    acc = op(self, acc, v);
                }
                acc
            }
            None => self.b.ins().f64const(empty),
        }
    }

    fn node(&mut self, id: ExprId) -> Value {
        let arena = self.arena;
        if let Some((inv, var)) = self.groups.get(&id) {
            let (mut acc, var) = (*inv, var.clone());
            let is_mul = matches!(arena.node(id), Node::Mul(_));
            for r in &var {
                let v = self.val(*r);
                acc = self.arith(if is_mul { Arith::Mul } else { Arith::Add }, acc, v);
            }
            return acc;
        }
        match arena.node(id) {
            Node::Const(bits) => self.b.ins().f64const(f64::from_bits(*bits)),
            Node::Var(v) => self.var(*v),
            Node::Add(v) => self.fold(v, 0.0, |l, a, b| l.arith(Arith::Add, a, b)),
            Node::Mul(v) => self.fold(v, 1.0, |l, a, b| l.arith(Arith::Mul, a, b)),
            Node::Pow(a, e) => self.pow(*a, *e),
            Node::Func(f, v) => match (f, v.as_slice()) {
                (Func::Atan2, [a, b]) => {
                    let (a, b) = (self.val(*a), self.val(*b));
                    self.call(self.imports.f2["atan2"], &[a, b])
                }
                (Func::Atan2, _) => self.b.ins().f64const(f64::NAN),
                (Func::Min | Func::Max, [first, rest @ ..]) => {
                    let is_min = *f == Func::Min;
                    let mut acc = self.val(*first);
                    let mut acc_number = self.is_number(*first);
                    for r in rest {
                        let x = self.val(*r);
                        acc = self.min_max(is_min, acc, acc_number, x, self.is_number(*r));
                        acc_number = acc_number || self.is_number(*r);
                    }
                    acc
                }
                (Func::Floor, [a]) => {
                    let a = self.val(*a);
                    self.b.ins().floor(a)
                }
                (Func::Sign, [a]) => {
                    let a = self.val(*a);
                    self.sign(a)
                }
                (Func::Min | Func::Max, []) => self.b.ins().f64const(f64::NAN),
                (Func::Sqrt, [a]) => {
                    let a = self.val(*a);
                    self.b.ins().sqrt(a)
                }
                (Func::Abs, [a]) => {
                    let a = self.val(*a);
                    self.b.ins().fabs(a)
                }
                (_, [a]) => {
                    let a = self.val(*a);
                    let id = self.imports.f1[f.name()];
                    self.call(id, &[a])
                }
                _ => self.b.ins().f64const(f64::NAN),
            },
            Node::Table(t, k, a) => {
                let Some(table) = self.tables.get(*t as usize) else {
                    return self.b.ins().f64const(f64::NAN);
                };
                if table.data.xs.len() <= INLINE_TABLE_KNOTS {
                    let a = self.val(*a);
                    return self.table_inline(&table.data, *k, a);
                }
                let tables = self.ptr_field(std::mem::offset_of!(Env, tables));
                let t = self.b.ins().iconst(types::I64, *t as i64);
                let k = self.b.ins().iconst(types::I64, *k as i64);
                let a = self.val(*a);
                self.call(self.imports.table, &[tables, t, k, a])
            }
            Node::Cmp(op, a, b) => {
                let cc = match op {
                    CmpOp::Lt => FloatCC::LessThan,
                    CmpOp::Le => FloatCC::LessThanOrEqual,
                    CmpOp::Gt => FloatCC::GreaterThan,
                    CmpOp::Ge => FloatCC::GreaterThanOrEqual,
                    CmpOp::Eq => FloatCC::Equal,
                    CmpOp::Ne => FloatCC::NotEqual,
                };
                let (a, b) = (self.val(*a), self.val(*b));
                let c = self.b.ins().fcmp(cc, a, b);
                self.bool_f64(id, c)
            }
            Node::And(a, b) => {
                let (a, b) = (self.truth(*a), self.truth(*b));
                let c = self.b.ins().band(a, b);
                self.bool_f64(id, c)
            }
            Node::Or(a, b) => {
                let (a, b) = (self.truth(*a), self.truth(*b));
                let c = self.b.ins().bor(a, b);
                self.bool_f64(id, c)
            }
            Node::Not(a) => {
                let a = self.truth(*a);
                let c = self.b.ins().bxor_imm_u(a, 1);
                self.bool_f64(id, c)
            }
            Node::Select(c, a, b) => {
                let c = self.truth(*c);
                let (a, b) = (self.val(*a), self.val(*b));
                self.b.ins().select(c, a, b)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{lazy_arms, LAZY_MIN_NODES};
    use crate::expr::{Arena, CmpOp, Func, Index, Node, Var};

    /// The arms of a small loop body, derived by hand from its DAG: `outer = if y > 0 { inner *
    /// sin(y) } else { 0 }` with `inner = if x > 0 { sin(x*y) + x } else { 0 }`, a second root
    /// `x*y`, and `small = if x > 1 { x + y } else { 0 }`. The inner select's arm owns `sin(x*y)`
    /// and the sum (not `x*y`, which the second root needs); the outer select's arm owns `inner`,
    /// its condition and `sin(y)`; `small`'s arm is one node with no call, cheaper computed.
    #[test]
    fn a_select_branches_around_what_only_its_arm_needs() {
        let mut a = Arena::default();
        let x = a.var(Var::StateElem(0, Index::Loop(0)));
        let y = a.var(Var::StateElem(1, Index::Loop(0)));
        let zero = a.zero();
        let one = a.one();
        let xy = a.make(Node::Mul(vec![x, y]));
        let sin_xy = a.make(Node::Func(Func::Sin, vec![xy]));
        let arm = a.make(Node::Add(vec![sin_xy, x]));
        let c_x = a.make(Node::Cmp(CmpOp::Gt, x, zero));
        let inner = a.make(Node::Select(c_x, arm, zero));
        let sin_y = a.make(Node::Func(Func::Sin, vec![y]));
        let outer_arm = a.make(Node::Mul(vec![inner, sin_y]));
        let c_y = a.make(Node::Cmp(CmpOp::Gt, y, zero));
        let outer = a.make(Node::Select(c_y, outer_arm, zero));
        let x_plus_y = a.make(Node::Add(vec![x, y]));
        let c_1 = a.make(Node::Cmp(CmpOp::Gt, x, one));
        let small = a.make(Node::Select(c_1, x_plus_y, zero));
        let roots = [outer, xy, small];
        let nodes: Vec<_> = a.topo_order(&roots).into_iter().filter(|&e| e != zero && e != one).collect();

        let lazy = lazy_arms(&a, &nodes, &roots, &[]);
        const { assert!(LAZY_MIN_NODES > 1, "a one-node arm is not worth a branch") };
        assert!(lazy.selects.contains(&inner) && lazy.selects.contains(&outer));
        assert!(!lazy.selects.contains(&small));
        for (node, home) in [(sin_xy, Some((inner, true))), (arm, Some((inner, true)))] {
            assert_eq!(lazy.home.get(&node).copied(), home);
        }
        for node in [inner, c_x, sin_y, outer_arm] {
            assert_eq!(lazy.home.get(&node).copied(), Some((outer, true)));
        }
        for node in [xy, x, y, outer, c_y, small, x_plus_y] {
            assert_eq!(lazy.home.get(&node), None);
        }
    }
}
