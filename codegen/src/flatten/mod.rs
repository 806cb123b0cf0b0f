//! Flattening: from a checked model and its components to one [`FlatModel`].
//!
//! The input is sema's [`Checked`] program: every model's declarations with their kinds, units and
//! sizes, its components and how they are connected, and its statements with the state each
//! equation is for. Flattening trusts those checks; what it still reports is what only it can see,
//! such as an initial value that depends on an input once components are connected, or an
//! algebraic loop through connections.
//!
//! Each component becomes an instance whose names are prefixed with its path (`em.psi_qs`). Signal
//! connections replace a component's input by an expression of its parent; rigid connections make
//! several Lagrangian coordinates one, so that every kinetic energy written against them adds. Lets
//! are substituted where they are used (the DAG shares them again, and emission binds shared nodes to
//! locals); an indexed let used at `T[i-1]` is its body shifted by one. The Lagrangian blocks of all
//! instances are summed and handed to [`crate::lagrange`].
//!
//! The work is split by section: `instances` builds the component tree and gives every declaration
//! its global id; `constants` evaluates defaults, sizes and indices; `statements` translates equations,
//! initial values, outputs and the Lagrangian; `events` translates `when` blocks; `expressions` translates
//! expressions and names.

use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap, HashSet};

use model_dsl::ast;
use model_dsl::diagnostic::Diagnostic;
use model_dsl::files::FileId;
use model_dsl::sema::{Checked, CheckedModel};

use crate::expr::{Arena, ExprId, Index, Var};
use crate::ir::*;
use crate::lagrange;

mod constants;
mod events;
mod expressions;
mod instances;
mod statements;

/// Flattens the root model of a checked program.
pub fn flatten(checked: &Checked<'_>) -> Result<FlatModel, Vec<Diagnostic>> {
    let mut l = Flattener::new(checked);
    l.run().map_err(|d| vec![d])?;
    Ok(l.finish())
}

type Res<T> = Result<T, Diagnostic>;

/// One model instance: the root, or a component (possibly nested).
struct Instance<'p> {
    prefix: String,
    /// The index of its model in [`Checked::models`].
    model: usize,
    components: BTreeMap<String, usize>,
    /// Inputs driven by the parent: input name -> the parent's expression.
    /// With each, the instance that wrote it (the parent, or the parent of a variant).
    connections: HashMap<String, (&'p ast::Expr, usize)>,
    /// Parameter defaults set from outside: by the parent, an ancestor (`set mg.gb.N`) or the
    /// variant this instance is the base of. Each value with the instance that wrote it, whose
    /// names it may use.
    sets: HashMap<String, (&'p ast::Expr, usize)>,
    /// For a variant (`extends`): the instance of its base, which holds everything it declares.
    base: Option<usize>,
    /// The global id of each declared name. Which declaration a name is was decided by the checks;
    /// this only numbers the declarations of this instance.
    ids: HashMap<String, Sym<'p>>,
}

#[derive(Clone, Debug)]
enum Sym<'p> {
    Param(u32),
    Input(u32),
    State(u32),
    Let(LetRef<'p>),
    Table(u32),
    /// An output: lowered like a scalar let.
    Output(&'p ast::Expr),
    Discrete(u32),
}

#[derive(Clone, Debug)]
struct LetRef<'p> {
    value: &'p ast::Expr,
    /// For an indexed let: the loop variable, the loop size parameter and its cyclic flag.
    looped: Option<(String, u32, bool)>,
}

/// How the loop variable is bound while lowering an expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Binding {
    /// Inside the loop, at offset `k` from the running index.
    Loop(i32),
    /// At a fixed element (constant or relative to the end).
    At(Index),
}

#[derive(Clone, Debug)]
struct LoopEnv {
    var: String,
    size: u32,
    cyclic: bool,
    binding: Binding,
}

/// A linear integer index form `a*i + b*n + c`.
#[derive(Clone, Copy, Debug, Default)]
struct Lin {
    i: i64,
    n: i64,
    c: i64,
    size: Option<u32>,
}

struct Flattener<'p> {
    checked: &'p Checked<'p>,
    arena: Arena,
    instances: Vec<Instance<'p>>,
    params: Vec<ParamInfo>,
    inputs: Vec<InputInfo>,
    states: Vec<StateInfo>,
    tables: Vec<TableInfo>,
    outputs: Vec<OutputInfo>,
    array_outputs: Vec<ArrayOutputInfo>,
    equations: Vec<Equation>,
    inits: Vec<Equation>,
    loops: Vec<Loop>,
    derivation: Vec<String>,
    let_memo: HashMap<(usize, String, Option<Binding>), ExprId>,
    in_progress: HashSet<(usize, String)>,
    /// Virtual displacement symbols: the coordinate state -> `Sym` id.
    delta_syms: Vec<u32>,
    lagrangian: lagrange::Lagrangian,
    lagrange_info: Option<LagrangeInfo>,
    discretes: Vec<DiscreteInfo>,
    events: Vec<EventInfo>,
    starts: Vec<(u32, ExprId)>,
    /// The number of `held` timers lowered so far in each instance, to name their variables.
    held_count: HashMap<usize, usize>,
    /// The parameters `const_eval` read since it was last cleared: what a default is derived from.
    const_reads: RefCell<Vec<u32>>,
    /// Each parameter's default while defaults are computed. A default may use parameters of other
    /// instances (`motor.em.T_FL`), which are numbered before any is computed, so each is computed
    /// when it is first used (see `constants::param_value`).
    param_values: RefCell<Vec<ParamValue<'p>>>,
    /// The parameters whose defaults are being computed, outermost first: the chain a default that
    /// depends on itself is reported with.
    eval_stack: RefCell<Vec<u32>>,
    /// Pairs (read, by): the default of parameter `by` was computed from parameter `read`.
    derived_from: RefCell<Vec<(u32, u32)>>,
    /// Array sizes whose parameter was not yet computed when the array named it: checked after.
    size_checks: Vec<(usize, ast::Span, String, u32)>,
}

/// A parameter's default on its way to a number.
#[derive(Clone, Copy, Debug)]
enum ParamValue<'p> {
    /// Not computed yet: the expression, the instance whose names it uses (the declaring one, or
    /// the one whose `set` or modifier gave it) and the declaring instance.
    Pending {
        value: &'p ast::Expr,
        scope: usize,
        inst: usize,
    },
    /// Being computed (it is on `eval_stack`): a use now is a default that depends on itself.
    InProgress,
    Done(f64),
}

/// A written unit as text, the way the generated metadata shows it.
fn unit_text(u: &Option<ast::UnitExpr>) -> String {
    fn go(u: &ast::UnitExpr, out: &mut String) {
        match u {
            ast::UnitExpr::One(_) => out.push('1'),
            ast::UnitExpr::Named(i) => out.push_str(&i.name),
            ast::UnitExpr::Mul(a, b, _) => {
                go(a, out);
                out.push('*');
                go(b, out);
            }
            ast::UnitExpr::Div(a, b, _) => {
                go(a, out);
                out.push('/');
                match **b {
                    ast::UnitExpr::Mul(..) | ast::UnitExpr::Div(..) => {
                        out.push('(');
                        go(b, out);
                        out.push(')');
                    }
                    _ => go(b, out),
                }
            }
            ast::UnitExpr::Pow(a, k, _) => {
                go(a, out);
                out.push_str(&format!("^{k}"));
            }
            ast::UnitExpr::PerUnit(b, _) => out.push_str(&format!("pu({})", b.name)),
        }
    }
    match u {
        None => String::new(),
        Some(u) => {
            let mut s = String::new();
            go(u, &mut s);
            s
        }
    }
}

/// The unit of a coordinate's speed, from the coordinate's written unit.
fn speed_unit(u: &Option<ast::UnitExpr>) -> String {
    let t = unit_text(u);
    if t.is_empty() || t == "1" {
        "1/s".into()
    } else if t.contains('/') {
        format!("({t})/s")
    } else {
        format!("{t}/s")
    }
}

impl<'p> Flattener<'p> {
    fn new(checked: &'p Checked<'p>) -> Self {
        Flattener {
            checked,
            arena: Arena::new(),
            instances: Vec::new(),
            params: Vec::new(),
            inputs: Vec::new(),
            states: Vec::new(),
            tables: Vec::new(),
            outputs: Vec::new(),
            array_outputs: Vec::new(),
            equations: Vec::new(),
            inits: Vec::new(),
            loops: Vec::new(),
            derivation: Vec::new(),
            let_memo: HashMap::new(),
            in_progress: HashSet::new(),
            delta_syms: Vec::new(),
            lagrangian: lagrange::Lagrangian::default(),
            lagrange_info: None,
            discretes: Vec::new(),
            events: Vec::new(),
            starts: Vec::new(),
            held_count: HashMap::new(),
            const_reads: RefCell::new(Vec::new()),
            param_values: RefCell::new(Vec::new()),
            eval_stack: RefCell::new(Vec::new()),
            derived_from: RefCell::new(Vec::new()),
            size_checks: Vec::new(),
        }
    }

    /// The checked model an instance instantiates.
    fn model_of(&self, inst: usize) -> &'p CheckedModel<'p> {
        let checked: &'p Checked<'p> = self.checked;
        &checked.models[self.instances[inst].model]
    }

    fn file_of(&self, inst: usize) -> FileId {
        self.model_of(inst).file
    }

    fn origin(&self, inst: usize, span: ast::Span) -> Origin {
        let sources = &self.checked.program.sources;
        let file = self.file_of(inst);
        let (line, _) = sources.line_col(file, span.start);
        Origin { file: sources.path(file).display().to_string(), line }
    }

    fn err(&self, inst: usize, span: ast::Span, msg: impl Into<String>) -> Diagnostic {
        Diagnostic::error(self.file_of(inst), span, msg.into())
    }

    /// The source text of a span of an instance's file, with runs of whitespace as one space.
    fn snippet(&self, inst: usize, span: ast::Span) -> String {
        let text = self.checked.program.sources.text(self.file_of(inst));
        text.get(span.start..span.end).unwrap_or("").split_whitespace().collect::<Vec<_>>().join(" ")
    }

    fn run(&mut self) -> Res<()> {
        // Instances, depth first from the root.
        self.make_instance(self.checked.root, String::new(), &BTreeMap::new());
        self.allocate()?;
        self.lower_statements()?;
        let lag = std::mem::take(&mut self.lagrangian);
        if !lag.coords.is_empty() {
            let (states, params, inputs, discretes) =
                (&self.states, &self.params, &self.inputs, &self.discretes);
            let names = |v: Var| match v {
                Var::Discrete(d) => discretes[d as usize].name.clone(),
                Var::State(s) => states[s as usize].name.clone(),
                Var::Param(p) => params[p as usize].name.clone(),
                Var::Input(i) => inputs[i as usize].name.clone(),
                Var::Time => "t".into(),
                _ => format!("{v:?}"),
            };
            let eqs = lagrange::derive(&mut self.arena, &lag, &self.params, &names)?;
            self.derivation.extend(eqs.notes);
            self.lagrange_info = Some(eqs.info);
            for (state, rhs, origin) in eqs.equations {
                self.equations.push(Equation { state, rhs, origin });
            }
        }
        // Equations in layout order, so that the derived display and the code follow the state list.
        self.equations.sort_by_key(|e| e.state);
        Ok(())
    }

    fn finish(self) -> FlatModel {
        let root = self.checked.root_model();
        let sources = &self.checked.program.sources;
        let origin = {
            let (line, _) = sources.line_col(root.file, root.syntax.span.start);
            Origin { file: sources.path(root.file).display().to_string(), line }
        };
        FlatModel {
            name: root.syntax.name.name.clone(),
            doc: root.syntax.doc.clone().unwrap_or_default(),
            origin,
            arena: self.arena,
            tables: self.tables,
            params: self.params,
            inputs: self.inputs,
            states: self.states,
            outputs: self.outputs,
            array_outputs: self.array_outputs,
            equations: self.equations,
            inits: self.inits,
            loops: self.loops,
            derivation: self.derivation,
            lagrange: self.lagrange_info,
            discretes: self.discretes,
            events: self.events,
            starts: self.starts,
        }
    }
}
