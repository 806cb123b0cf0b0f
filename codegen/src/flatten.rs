//! Flattening: from a checked model and its components to one [`FlatModel`].
//!
//! Each component becomes an instance whose names are prefixed with its path (`em.psi_qs`). Signal
//! connections replace a component's input by an expression of its parent; rigid connections make
//! several Lagrangian coordinates one, so that every kinetic energy written against them adds. Lets
//! are substituted where they are used (the DAG shares them again, and emission binds shared nodes to
//! locals); an indexed let used at `T[i-1]` is its body shifted by one. The Lagrangian blocks of all
//! instances are summed and handed to [`crate::lagrange`].

use std::collections::{BTreeMap, HashMap, HashSet};

use model_dsl::ast::{self, BinOp, ExprKind, Item, UnOp};
use model_dsl::diagnostic::Diagnostic;
use model_dsl::files::FileId;
use model_dsl::source::Program;

use crate::expr::{Arena, CmpOp, ExprId, Func, Index, Var};
use crate::ir::*;
use crate::lagrange;
use crate::table::{Interp, TableData};

/// Flattens the root model of a checked program.
pub fn flatten(program: &Program) -> Result<FlatModel, Vec<Diagnostic>> {
    let mut l = Lowerer::new(program);
    l.run().map_err(|d| vec![d])?;
    Ok(l.finish())
}

type Res<T> = Result<T, Diagnostic>;

/// One model instance: the root, or a component (possibly nested).
struct Instance {
    prefix: String,
    model: usize,
    parent: Option<usize>,
    components: BTreeMap<String, usize>,
    /// Inputs driven by the parent: input name -> the parent's expression.
    connections: HashMap<String, ast::Expr>,
    /// Parameter defaults set by the parent.
    sets: HashMap<String, ast::Expr>,
    names: HashMap<String, Sym>,
}

#[derive(Clone, Debug)]
enum Sym {
    Param(u32),
    Input(u32),
    State(u32),
    /// A let, by its item path (indices into nested item lists) and the loop that defines it.
    Let(LetRef),
    Table(u32),
    /// An output: lowered like a scalar let.
    Output(ast::Expr),
    Discrete(u32),
}

#[derive(Clone, Debug)]
struct LetRef {
    value: ast::Expr,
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

struct Lowerer<'p> {
    program: &'p Program,
    arena: Arena,
    instances: Vec<Instance>,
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
}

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

impl<'p> Lowerer<'p> {
    fn new(program: &'p Program) -> Self {
        Lowerer {
            program,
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
        }
    }

    fn file_of(&self, inst: usize) -> FileId {
        self.program.models[self.instances[inst].model].file
    }

    fn model_of(&self, inst: usize) -> &'p ast::Model {
        &self.program.models[self.instances[inst].model].model
    }

    fn origin(&self, inst: usize, span: ast::Span) -> Origin {
        let file = self.file_of(inst);
        let (line, _) = self.program.sources.line_col(file, span.start);
        Origin { file: self.program.sources.path(file).display().to_string(), line }
    }

    fn err(&self, inst: usize, span: ast::Span, msg: impl Into<String>) -> Diagnostic {
        Diagnostic::error(self.file_of(inst), span, msg.into())
    }

    fn run(&mut self) -> Res<()> {
        // Instances, depth first from the root.
        self.make_instance(self.program.root, String::new(), None)?;
        self.declare()?;
        self.lower_items()?;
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

    fn make_instance(&mut self, model: usize, prefix: String, parent: Option<usize>) -> Res<usize> {
        let id = self.instances.len();
        self.instances.push(Instance {
            prefix: prefix.clone(),
            model,
            parent,
            components: BTreeMap::new(),
            connections: HashMap::new(),
            sets: HashMap::new(),
            names: HashMap::new(),
        });
        let m = &self.program.models[model].model;
        for item in &m.items {
            match item {
                Item::Component { name, model: mname, .. } => {
                    let Some(idx) =
                        self.program.models.iter().position(|lm| lm.model.name.name == mname.name)
                    else {
                        return Err(self.err(
                            id,
                            mname.span,
                            format!("no model named `{}` is loaded", mname.name),
                        ));
                    };
                    let child = self.make_instance(idx, format!("{prefix}{}.", name.name), Some(id))?;
                    self.instances[id].components.insert(name.name.clone(), child);
                }
                _ => {}
            }
        }
        for item in &m.items {
            match item {
                Item::Connect { from, to, .. } => {
                    let child = self.component_of(id, to)?;
                    let input = to.parts.last().map(|p| p.name.clone()).unwrap_or_default();
                    self.instances[child].connections.insert(input, from.clone());
                }
                Item::Set { target, value, .. } => {
                    let child = self.component_of(id, target)?;
                    let param = target.parts.last().map(|p| p.name.clone()).unwrap_or_default();
                    self.instances[child].sets.insert(param, value.clone());
                }
                _ => {}
            }
        }
        Ok(id)
    }

    /// The component instance a dotted path `comp.member` names.
    fn component_of(&self, inst: usize, path: &ast::Path) -> Res<usize> {
        if path.parts.len() != 2 {
            return Err(self.err(inst, path.span, "expected `component.member`"));
        }
        self.instances[inst].components.get(&path.parts[0].name).copied().ok_or_else(|| {
            self.err(inst, path.parts[0].span, format!("no component named `{}`", path.parts[0].name))
        })
    }

    /// First pass: every declaration gets its global id, states in layout order.
    fn declare(&mut self) -> Res<()> {
        // Rigid connections: union of coordinates, by (instance, coord name).
        let mut coord_keys: Vec<(usize, String)> = Vec::new();
        let mut coord_decl: Vec<(usize, ast::Coord)> = Vec::new();
        for inst in 0..self.instances.len() {
            let m = self.model_of(inst);
            for item in &m.items {
                if let Item::Lagrangian(lag) = item {
                    for c in &lag.coords {
                        coord_keys.push((inst, c.coord.name.clone()));
                        coord_decl.push((inst, c.clone()));
                    }
                }
            }
        }
        let mut parent: Vec<usize> = (0..coord_keys.len()).collect();
        fn find(p: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while p[r] != r {
                r = p[r];
            }
            p[i] = r;
            r
        }
        for inst in 0..self.instances.len() {
            let m = self.model_of(inst);
            for item in &m.items {
                if let Item::Rigid { coords, .. } = item {
                    let mut ids = Vec::new();
                    for path in coords {
                        let (target, name) = if path.parts.len() == 1 {
                            (inst, path.parts[0].name.clone())
                        } else {
                            (self.component_of(inst, path)?, path.parts[1].name.clone())
                        };
                        let Some(k) = coord_keys.iter().position(|(i, n)| *i == target && *n == name) else {
                            return Err(self.err(inst, path.span, "expected a generalized coordinate"));
                        };
                        ids.push(k);
                    }
                    for w in ids.windows(2) {
                        let (a, b) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
                        // The earlier declaration represents the merged shaft.
                        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                        parent[hi] = lo;
                    }
                }
            }
        }

        // Scalar states first (plain states and coordinates in declaration order), then arrays.
        let mut scalar: Vec<(usize, StateInfo, Vec<String>)> = Vec::new();
        let mut arrays: Vec<(usize, StateInfo, String)> = Vec::new();
        let mut coord_state: HashMap<usize, (usize, usize)> = HashMap::new();
        for inst in 0..self.instances.len() {
            let m = self.model_of(inst);
            let prefix = self.instances[inst].prefix.clone();
            for item in &m.items {
                match item {
                    Item::State { decl, .. } => {
                        let info = StateInfo {
                            name: format!("{prefix}{}", decl.name.name),
                            unit: unit_text(&decl.unit),
                            doc: decl.doc.clone().unwrap_or_default(),
                            size: None,
                            kind: StateKind::Plain,
                            origin: self.origin(inst, decl.span),
                        };
                        if decl.size.is_some() {
                            arrays.push((inst, info, decl.name.name.clone()));
                        } else {
                            scalar.push((inst, info, vec![decl.name.name.clone()]));
                        }
                    }
                    Item::Lagrangian(lag) => {
                        for c in &lag.coords {
                            let k = coord_keys
                                .iter()
                                .position(|(i, n)| *i == inst && *n == c.coord.name)
                                .unwrap_or(0);
                            let root = find(&mut parent, k);
                            if root != k {
                                continue;
                            }
                            let origin = self.origin(inst, c.span);
                            coord_state.insert(k, (scalar.len(), scalar.len() + 1));
                            scalar.push((
                                inst,
                                StateInfo {
                                    name: format!("{prefix}{}", c.coord.name),
                                    unit: unit_text(&c.unit),
                                    doc: c.doc.clone().unwrap_or_default(),
                                    size: None,
                                    kind: StateKind::Coord,
                                    origin: origin.clone(),
                                },
                                vec![],
                            ));
                            scalar.push((
                                inst,
                                StateInfo {
                                    name: format!("{prefix}{}", c.speed.name),
                                    unit: speed_unit(&c.unit),
                                    doc: c.doc.clone().unwrap_or_default(),
                                    size: None,
                                    kind: StateKind::Speed,
                                    origin,
                                },
                                vec![],
                            ));
                        }
                    }
                    _ => {}
                }
            }
        }
        // Bind coordinate and speed names in every instance that declares them (merged ones too).
        for (k, (inst, c)) in coord_decl.iter().enumerate() {
            let root = find(&mut parent, k);
            let (qs, ws) = coord_state[&root];
            self.instances[*inst].names.insert(c.coord.name.clone(), Sym::State(qs as u32));
            self.instances[*inst].names.insert(c.speed.name.clone(), Sym::State(ws as u32));
        }
        for (i, (inst, info, names)) in scalar.into_iter().enumerate() {
            for n in names {
                self.instances[inst].names.insert(n, Sym::State(i as u32));
            }
            self.states.push(info);
        }

        // Parameters, inputs, tables, lets and outputs.
        for inst in 0..self.instances.len() {
            let m = self.model_of(inst);
            let prefix = self.instances[inst].prefix.clone();
            for item in &m.items {
                match item {
                    Item::Param { decl, default } => {
                        let value = match self.instances[inst].sets.get(&decl.name.name).cloned() {
                            Some(set) => {
                                let parent = self.instances[inst].parent.unwrap_or(inst);
                                self.const_eval(parent, &set)?
                            }
                            None => self.const_eval(inst, default)?,
                        };
                        let size = match &decl.size {
                            None => None,
                            Some(s) => Some(self.size_param(inst, s)?),
                        };
                        let id = self.params.len() as u32;
                        self.params.push(ParamInfo {
                            name: format!("{prefix}{}", decl.name.name),
                            unit: unit_text(&decl.unit),
                            doc: decl.doc.clone().unwrap_or_default(),
                            default: value,
                            size,
                            is_size: false,
                            origin: self.origin(inst, decl.span),
                        });
                        self.instances[inst].names.insert(decl.name.name.clone(), Sym::Param(id));
                    }
                    Item::Input { decl, default } => {
                        if self.instances[inst].connections.contains_key(&decl.name.name) {
                            continue;
                        }
                        let value = self.const_eval(inst, default)?;
                        let id = self.inputs.len() as u32;
                        self.inputs.push(InputInfo {
                            name: format!("{prefix}{}", decl.name.name),
                            unit: unit_text(&decl.unit),
                            doc: decl.doc.clone().unwrap_or_default(),
                            default: value,
                            origin: self.origin(inst, decl.span),
                        });
                        self.instances[inst].names.insert(decl.name.name.clone(), Sym::Input(id));
                    }
                    Item::Table(t) => {
                        let mut xs = Vec::new();
                        let mut ys = Vec::new();
                        for (x, y) in &t.points {
                            xs.push(self.const_eval(inst, x)?);
                            ys.push(self.const_eval(inst, y)?);
                        }
                        let interp = match t.interp {
                            ast::Interp::Linear => Interp::Linear,
                            ast::Interp::Pchip => Interp::Pchip,
                        };
                        let data = TableData::new(xs, ys, interp).map_err(|e| self.err(inst, t.span, e))?;
                        let id = self.tables.len() as u32;
                        self.tables.push(TableInfo {
                            name: format!("{prefix}{}", t.name.name),
                            data,
                            origin: self.origin(inst, t.span),
                        });
                        self.instances[inst].names.insert(t.name.name.clone(), Sym::Table(id));
                    }
                    Item::Let { target, value, .. } => {
                        let name = target.name.parts[0].name.clone();
                        self.instances[inst]
                            .names
                            .insert(name, Sym::Let(LetRef { value: value.clone(), looped: None }));
                    }
                    Item::Output { decl, value, .. } => {
                        self.instances[inst].names.insert(decl.name.name.clone(), Sym::Output(value.clone()));
                    }
                    Item::Discrete { decl, init } => {
                        let value = self.const_eval(inst, init)?;
                        let id = self.discretes.len() as u32;
                        self.discretes.push(DiscreteInfo {
                            name: format!("{prefix}{}", decl.name.name),
                            unit: unit_text(&decl.unit),
                            doc: decl.doc.clone().unwrap_or_default(),
                            init: value,
                            hidden: false,
                            origin: self.origin(inst, decl.span),
                        });
                        self.instances[inst].names.insert(decl.name.name.clone(), Sym::Discrete(id));
                    }
                    _ => {}
                }
            }
            // Lets inside loops, which need the loop's size.
            for item in &m.items {
                if let Item::For(f) = item {
                    let size = self.loop_size(inst, f)?;
                    for it in &f.items {
                        if let Item::Let { target, value, .. } = it {
                            let name = target.name.parts[0].name.clone();
                            self.instances[inst].names.insert(
                                name,
                                Sym::Let(LetRef {
                                    value: value.clone(),
                                    looped: Some((f.var.name.clone(), size, f.cyclic)),
                                }),
                            );
                        }
                    }
                }
            }
        }
        // Array states: allocated after all scalar states.
        for (inst, mut info, name) in arrays {
            let m = self.model_of(inst);
            let decl_size = m.items.iter().find_map(|it| match it {
                Item::State { decl, .. } if decl.name.name == name => decl.size.clone(),
                _ => None,
            });
            if let Some(s) = decl_size {
                info.size = Some(self.size_param(inst, &s)?);
            }
            let id = self.states.len() as u32;
            self.states.push(info);
            self.instances[inst].names.insert(name, Sym::State(id));
        }
        for s in self.states.iter().filter_map(|s| s.size).collect::<Vec<_>>() {
            self.params[s as usize].is_size = true;
        }
        for p in self.params.iter().filter_map(|p| p.size).collect::<Vec<_>>() {
            self.params[p as usize].is_size = true;
        }
        Ok(())
    }

    fn size_param(&mut self, inst: usize, s: &ast::Size) -> Res<u32> {
        match s {
            ast::Size::Param(id) => match self.instances[inst].names.get(&id.name) {
                Some(Sym::Param(p)) => Ok(*p),
                _ => Err(self.err(
                    inst,
                    id.span,
                    format!("the size `{}` must be a parameter declared before it", id.name),
                )),
            },
            ast::Size::Literal(v, span) => {
                // A literal size becomes a hidden parameter so that all sizes are handled alike.
                let name = format!("{}__size{}", self.instances[inst].prefix, v);
                if let Some(p) = self.params.iter().position(|p| p.name == name) {
                    return Ok(p as u32);
                }
                let id = self.params.len() as u32;
                self.params.push(ParamInfo {
                    name,
                    unit: "1".into(),
                    doc: "array size".into(),
                    default: *v as f64,
                    size: None,
                    is_size: true,
                    origin: self.origin(inst, *span),
                });
                Ok(id)
            }
        }
    }

    fn loop_size(&mut self, inst: usize, f: &ast::ForBlock) -> Res<u32> {
        let lo = self.lin(inst, &f.lo, None)?;
        let hi = self.lin(inst, &f.hi, None)?;
        if lo.i != 0 || lo.n != 0 || lo.c != 1 || hi.i != 0 || hi.n != 1 || hi.c != 0 {
            return Err(self.err(
                inst,
                f.lo.span.to(f.hi.span),
                "expected a loop range `1..SIZE` with SIZE a size parameter",
            ));
        }
        hi.size.ok_or_else(|| self.err(inst, f.hi.span, "expected a size parameter"))
    }

    /// A constant expression: numbers, `pi` and other parameters' defaults.
    fn const_eval(&self, inst: usize, e: &ast::Expr) -> Res<f64> {
        let v = match &e.kind {
            ExprKind::Number(v) => *v,
            ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == "pi" => std::f64::consts::PI,
            ExprKind::Name(p) if p.parts.len() == 1 => match self.instances[inst].names.get(&p.parts[0].name)
            {
                Some(Sym::Param(id)) => self.params[*id as usize].default,
                _ => {
                    return Err(self.err(
                        inst,
                        e.span,
                        "expected a constant: a number or a parameter declared before this one",
                    ))
                }
            },
            ExprKind::Unary(UnOp::Neg, a) => -self.const_eval(inst, a)?,
            ExprKind::Binary(op, a, b) => {
                let (a, b) = (self.const_eval(inst, a)?, self.const_eval(inst, b)?);
                match op {
                    BinOp::Add => a + b,
                    BinOp::Sub => a - b,
                    BinOp::Mul => a * b,
                    BinOp::Div => a / b,
                    BinOp::Pow => a.powf(b),
                    _ => return Err(self.err(inst, e.span, "expected an arithmetic constant")),
                }
            }
            ExprKind::Call(f, args) if args.len() == 1 => {
                let a = self.const_eval(inst, &args[0])?;
                match f.name.as_str() {
                    "sqrt" => a.sqrt(),
                    "exp" => a.exp(),
                    "ln" | "log" => a.ln(),
                    "sin" => a.sin(),
                    "cos" => a.cos(),
                    "abs" => a.abs(),
                    _ => return Err(self.err(inst, e.span, "expected a constant expression")),
                }
            }
            _ => return Err(self.err(inst, e.span, "expected a constant expression")),
        };
        Ok(v)
    }

    /// The linear index form of an index expression.
    fn lin(&self, inst: usize, e: &ast::Expr, lp: Option<&LoopEnv>) -> Res<Lin> {
        match &e.kind {
            ExprKind::Number(v) if v.fract() == 0.0 => Ok(Lin { c: *v as i64, ..Lin::default() }),
            ExprKind::Name(p) if p.parts.len() == 1 => {
                let name = &p.parts[0].name;
                if let Some(l) = lp.filter(|l| &l.var == name) {
                    return Ok(match l.binding {
                        Binding::Loop(k) => Lin { i: 1, c: k as i64, ..Lin::default() },
                        Binding::At(Index::Const(c)) => Lin { c, ..Lin::default() },
                        Binding::At(Index::End(o)) => {
                            Lin { n: 1, c: o, size: Some(l.size), ..Lin::default() }
                        }
                        Binding::At(Index::Loop(k)) => Lin { i: 1, c: k as i64, ..Lin::default() },
                    });
                }
                match self.instances[inst].names.get(name) {
                    Some(Sym::Param(id)) => Ok(Lin { n: 1, size: Some(*id), ..Lin::default() }),
                    _ => Err(self.err(
                        inst,
                        e.span,
                        "expected an index: the loop variable, an integer or a size parameter",
                    )),
                }
            }
            ExprKind::Unary(UnOp::Neg, a) => {
                let a = self.lin(inst, a, lp)?;
                Ok(Lin { i: -a.i, n: -a.n, c: -a.c, size: a.size })
            }
            ExprKind::Binary(op @ (BinOp::Add | BinOp::Sub), a, b) => {
                let a = self.lin(inst, a, lp)?;
                let b = self.lin(inst, b, lp)?;
                let s = if *op == BinOp::Add { 1 } else { -1 };
                if a.size.is_some() && b.size.is_some() && a.size != b.size {
                    return Err(self.err(inst, e.span, "an index may use only one size parameter"));
                }
                Ok(Lin { i: a.i + s * b.i, n: a.n + s * b.n, c: a.c + s * b.c, size: a.size.or(b.size) })
            }
            _ => Err(self.err(inst, e.span, "expected an index: `i`, `i + K`, an integer or `n - K`")),
        }
    }

    /// Resolves an index into an array of size `size`, wrapping in a cyclic loop.
    fn index(&self, inst: usize, e: &ast::Expr, size: u32, lp: Option<&LoopEnv>) -> Res<Index> {
        let l = self.lin(inst, e, lp)?;
        let cyclic = lp.map(|l| l.cyclic).unwrap_or(false);
        if let Some(s) = l.size {
            if s != size && l.n != 0 {
                return Err(self.err(
                    inst,
                    e.span,
                    "this index uses a different size parameter than the array's",
                ));
            }
        }
        let idx = match (l.i, l.n) {
            (1, 0) => {
                if let Some(lp) = lp {
                    if lp.size != size {
                        return Err(self.err(
                            inst,
                            e.span,
                            "the loop runs over a different size than this array's",
                        ));
                    }
                }
                Index::Loop(l.c as i32)
            }
            (0, 0) => Index::Const(l.c),
            (0, 1) => Index::End(l.c),
            _ => {
                return Err(self.err(inst, e.span, "expected an index: `i`, `i + K`, an integer or `n - K`"))
            }
        };
        Ok(match idx {
            Index::Loop(k) if !cyclic && k != 0 => {
                return Err(self.err(
                    inst,
                    e.span,
                    format!("index out of range: `i{k:+}` leaves 1..n in a loop that is not cyclic"),
                ))
            }
            Index::Const(c) if c < 1 => {
                if cyclic {
                    Index::End(c)
                } else {
                    return Err(self.err(inst, e.span, format!("index out of range: {c} is below 1")));
                }
            }
            Index::End(o) if o > 0 => {
                if cyclic {
                    Index::Const(o)
                } else {
                    return Err(self.err(inst, e.span, format!("index out of range: n{o:+} is above n")));
                }
            }
            other => other,
        })
    }

    /// Second pass: equations, initial values, outputs and Lagrangian terms.
    fn lower_items(&mut self) -> Res<()> {
        for inst in 0..self.instances.len() {
            let m = self.model_of(inst);
            for item in &m.items {
                self.lower_item(inst, item, None)?;
            }
        }
        // Indexed outputs of every instance, named by their path (`chain.T_link`): a composed model
        // cannot index a component's array from outside, so a component's profiles reach the
        // simulator this way.
        for inst in 0..self.instances.len() {
            let m = self.model_of(inst);
            let prefix = self.instances[inst].prefix.clone();
            for item in &m.items {
                let Item::For(f) = item else { continue };
                let size = self.loop_size(inst, f)?;
                let env =
                    LoopEnv { var: f.var.name.clone(), size, cyclic: f.cyclic, binding: Binding::Loop(0) };
                for it in &f.items {
                    if let Item::Output { decl, value, .. } = it {
                        let expr = self.expr(inst, value, Some(&env))?;
                        self.array_outputs.push(ArrayOutputInfo {
                            name: format!("{prefix}{}", decl.name.name),
                            unit: unit_text(&decl.unit),
                            doc: decl.doc.clone().unwrap_or_default(),
                            size,
                            cyclic: f.cyclic,
                            expr,
                            origin: self.origin(inst, decl.span),
                        });
                    }
                }
            }
        }
        // Root outputs.
        let m = self.model_of(0);
        for item in &m.items {
            if let Item::Output { decl, value, .. } = item {
                let expr = self.expr(0, value, None)?;
                self.outputs.push(OutputInfo {
                    name: decl.name.name.clone(),
                    unit: unit_text(&decl.unit),
                    doc: decl.doc.clone().unwrap_or_default(),
                    expr,
                    origin: self.origin(0, decl.span),
                });
            }
        }
        Ok(())
    }

    fn state_of(&self, inst: usize, target: &ast::Target) -> Res<u32> {
        // `init comp.x = ..` sets a component's state from its parent.
        let (scope, name) = match target.name.parts.as_slice() {
            [one] => (inst, &one.name),
            [_, member] => (self.component_of(inst, &target.name)?, &member.name),
            _ => return Err(self.err(inst, target.span, "expected a state or `component.state`")),
        };
        match self.instances[scope].names.get(name) {
            Some(Sym::State(s)) => Ok(*s),
            _ => Err(self.err(inst, target.span, format!("`{name}` is not a state"))),
        }
    }

    /// Initial values are evaluated before the run: they may use parameters, not states or inputs.
    fn check_initial(&self, inst: usize, e: ExprId, span: ast::Span) -> Res<()> {
        let mut roots = vec![e];
        roots.extend(self.arena.sums_needed(&[e]).into_iter().map(|k| self.arena.sum_info(k).body));
        for v in self.arena.free_vars_many(&roots) {
            let what = match v {
                Var::State(_) | Var::StateElem(..) => "a state",
                Var::Input(_) => "an input",
                Var::Time => "the time `t`",
                _ => continue,
            };
            return Err(self
                .err(
                    inst,
                    span,
                    format!("an initial value may use only parameters, but this one uses {what}"),
                )
                .with_label("initial values are computed from parameters before the run starts"));
        }
        Ok(())
    }

    fn lower_item(&mut self, inst: usize, item: &Item, lp: Option<&LoopEnv>) -> Res<()> {
        match item {
            Item::State { decl, init: Some(init) } if decl.size.is_none() => {
                let s = self.state_of(
                    inst,
                    &ast::Target {
                        name: ast::Path { parts: vec![decl.name.clone()], span: decl.span },
                        index: None,
                        span: decl.span,
                    },
                )?;
                let rhs = self.expr(inst, init, None)?;
                self.check_initial(inst, rhs, init.span)?;
                self.inits.push(Equation { state: s, rhs, origin: self.origin(inst, decl.span) });
            }
            Item::Der { target, value, span } | Item::Init { target, value, span } => {
                let is_der = matches!(item, Item::Der { .. });
                let s = self.state_of(inst, target)?;
                let origin = self.origin(inst, *span);
                let rhs = self.expr(inst, value, lp)?;
                if !is_der {
                    self.check_initial(inst, rhs, value.span)?;
                }
                let eq = Equation { state: s, rhs, origin };
                match (lp, is_der) {
                    (None, true) => self.equations.push(eq),
                    (None, false) => self.inits.push(eq),
                    (Some(_), _) => {
                        let lpi = self.loops.len() - 1;
                        if is_der {
                            self.loops[lpi].equations.push(eq);
                        } else {
                            self.loops[lpi].inits.push(eq);
                        }
                    }
                }
            }
            Item::When(w) if lp.is_none() => self.lower_when(inst, w)?,
            Item::For(f) => {
                let size = self.loop_size(inst, f)?;
                self.loops.push(Loop {
                    size,
                    cyclic: f.cyclic,
                    equations: vec![],
                    inits: vec![],
                    origin: self.origin(inst, f.span),
                });
                let env =
                    LoopEnv { var: f.var.name.clone(), size, cyclic: f.cyclic, binding: Binding::Loop(0) };
                for it in &f.items {
                    self.lower_item(inst, it, Some(&env))?;
                }
            }
            Item::Lagrangian(lag) => {
                for c in &lag.coords {
                    let Some(Sym::State(q)) = self.instances[inst].names.get(&c.coord.name).cloned() else {
                        continue;
                    };
                    let Some(Sym::State(w)) = self.instances[inst].names.get(&c.speed.name).cloned() else {
                        continue;
                    };
                    if !self.lagrangian.coords.iter().any(|cd| cd.q == q) {
                        self.lagrangian.coords.push(lagrange::CoordRef {
                            q,
                            w,
                            origin: self.origin(inst, c.span),
                        });
                    }
                }
                for e in &lag.kinetic {
                    let x = self.expr(inst, e, None)?;
                    self.lagrangian.kinetic.push(x);
                }
                for e in &lag.potential {
                    let x = self.expr(inst, e, None)?;
                    self.lagrangian.potential.push(x);
                }
                for e in &lag.dissipation {
                    let x = self.expr(inst, e, None)?;
                    self.lagrangian.dissipation.push(x);
                }
                for e in &lag.virtual_work {
                    let x = self.expr(inst, e, None)?;
                    self.lagrangian.virtual_work.push(x);
                }
                for (q, e) in &lag.forces {
                    let Some(Sym::State(qs)) = self.instances[inst].names.get(&q.name).cloned() else {
                        return Err(self.err(inst, q.span, "expected a generalized coordinate"));
                    };
                    let x = self.expr(inst, e, None)?;
                    self.lagrangian.forces.push((qs, x));
                }
                self.lagrangian.span_origin.get_or_insert(self.origin(inst, lag.span));
                self.lagrangian.file.get_or_insert((self.file_of(inst), lag.span));
            }
            _ => {}
        }
        Ok(())
    }

    /// The source text of a span of an instance's file, with runs of whitespace as one space.
    fn snippet(&self, inst: usize, span: ast::Span) -> String {
        let text = self.program.sources.text(self.file_of(inst));
        text.get(span.start..span.end).unwrap_or("").split_whitespace().collect::<Vec<_>>().join(" ")
    }

    /// Lowers a `when` block into events (see [`crate::ir`]): one per comparison of the condition,
    /// and for `held(COND, DURATION)` a hidden discrete with the time since which `COND` has held,
    /// events that start and stop it, and the timer event `t - since - DURATION`.
    fn lower_when(&mut self, inst: usize, w: &ast::When) -> Res<()> {
        let origin = self.origin(inst, w.span);
        let prefix = self.instances[inst].prefix.clone();
        let who =
            if prefix.is_empty() { String::new() } else { format!("{}: ", prefix.trim_end_matches('.')) };
        let cond = w.trigger.cond();
        let mut atoms: Vec<&ast::Expr> = Vec::new();
        fn disjuncts<'e>(e: &'e ast::Expr, out: &mut Vec<&'e ast::Expr>) {
            match &e.kind {
                ExprKind::Binary(BinOp::Or, a, b) => {
                    disjuncts(a, out);
                    disjuncts(b, out);
                }
                _ => out.push(e),
            }
        }
        disjuncts(cond, &mut atoms);
        // Each comparison: its event function (>= 0 where it holds), its truth value, its text.
        let mut parts: Vec<(ExprId, ExprId, String)> = Vec::new();
        for a in &atoms {
            let ExprKind::Binary(op, l, r) = &a.kind else {
                return Err(self.err(inst, a.span, "expected a comparison with `<`, `<=`, `>` or `>=`"));
            };
            let (lx, rx) = (self.expr(inst, l, None)?, self.expr(inst, r, None)?);
            let g = match op {
                BinOp::Gt | BinOp::Ge => self.arena.sub(lx, rx),
                BinOp::Lt | BinOp::Le => self.arena.sub(rx, lx),
                _ => return Err(self.err(inst, a.span, "expected a comparison with `<`, `<=`, `>` or `>=`")),
            };
            let truth = self.expr(inst, a, None)?;
            parts.push((g, truth, self.snippet(inst, a.span)));
        }
        let m = parts.len();
        // With several comparisons, one of them becoming true makes the condition true only if
        // none of the others already holds.
        let mut guards = Vec::with_capacity(m);
        for j in 0..m {
            let others: Vec<ExprId> =
                parts.iter().enumerate().filter(|(i, _)| *i != j).map(|(_, p)| p.1).collect();
            guards.push(match others.split_first() {
                None => None,
                Some((&first, rest)) => {
                    let any = rest.iter().fold(first, |acc, &o| self.arena.or(acc, o));
                    Some(self.arena.not(any))
                }
            });
        }
        let mut assigns = Vec::with_capacity(w.assigns.len());
        for a in &w.assigns {
            let [target] = a.target.parts.as_slice() else {
                return Err(self.err(inst, a.target.span, "expected a discrete variable of this model"));
            };
            let Some(Sym::Discrete(d)) = self.instances[inst].names.get(&target.name).cloned() else {
                return Err(self.err(
                    inst,
                    target.span,
                    format!("`{}` is not a discrete variable of this model", target.name),
                ));
            };
            let v = self.expr(inst, &a.value, None)?;
            assigns.push((d, v));
        }
        let cond_text = self.snippet(inst, cond.span);
        match &w.trigger {
            ast::Trigger::Cond(_) => {
                for (j, (g, _, text)) in parts.iter().enumerate() {
                    let description = if m == 1 {
                        format!("{who}when {cond_text} ({origin})")
                    } else {
                        format!("{who}when {cond_text}: {text} ({origin})")
                    };
                    self.events.push(EventInfo {
                        g: *g,
                        guard: guards[j],
                        assigns: assigns.clone(),
                        origin: origin.clone(),
                        description,
                    });
                }
            }
            ast::Trigger::Held { duration, span, .. } => {
                let k = {
                    let c = self.held_count.entry(inst).or_insert(0);
                    *c += 1;
                    *c
                };
                let held_text = self.snippet(inst, *span);
                let s = self.discretes.len() as u32;
                self.discretes.push(DiscreteInfo {
                    name: format!("{prefix}held_since.{k}"),
                    unit: "s".into(),
                    doc: format!("the time since which `{cond_text}` has held, +inf while it does not"),
                    init: f64::INFINITY,
                    hidden: true,
                    origin: origin.clone(),
                });
                let since = self.arena.var(Var::Discrete(s));
                let t = self.arena.var(Var::Time);
                let inf = self.arena.constant(f64::INFINITY);
                for (j, (g, _, text)) in parts.iter().enumerate() {
                    let description = if m == 1 {
                        format!("{who}{held_text} starts ({origin})")
                    } else {
                        format!("{who}{held_text} starts: {text} ({origin})")
                    };
                    self.events.push(EventInfo {
                        g: *g,
                        guard: guards[j],
                        assigns: vec![(s, t)],
                        origin: origin.clone(),
                        description,
                    });
                }
                for (j, (g, _, text)) in parts.iter().enumerate() {
                    let description = if m == 1 {
                        format!("{who}{held_text} stops ({origin})")
                    } else {
                        format!("{who}{held_text} stops: {text} no longer holds ({origin})")
                    };
                    let fall = self.arena.neg(*g);
                    self.events.push(EventInfo {
                        g: fall,
                        guard: guards[j],
                        assigns: vec![(s, inf)],
                        origin: origin.clone(),
                        description,
                    });
                }
                let d = self.expr(inst, duration, None)?;
                let elapsed = self.arena.sub(t, since);
                let g = self.arena.sub(elapsed, d);
                let description = format!("{who}when {held_text} ({origin})");
                self.events.push(EventInfo { g, guard: None, assigns, origin, description });
                let holds = parts.iter().skip(1).fold(parts[0].1, |acc, p| self.arena.or(acc, p.1));
                let start = self.arena.select(holds, t, inf);
                self.starts.push((s, start));
            }
        }
        Ok(())
    }

    /// The virtual displacement symbol of coordinate state `q`.
    fn delta_sym(&mut self, q: u32) -> u32 {
        if let Some(i) = self.delta_syms.iter().position(|&s| s == q) {
            return lagrange::DELTA_BASE + i as u32;
        }
        self.delta_syms.push(q);
        self.lagrangian.delta_of.push((q, lagrange::DELTA_BASE + self.delta_syms.len() as u32 - 1));
        lagrange::DELTA_BASE + self.delta_syms.len() as u32 - 1
    }

    fn expr(&mut self, inst: usize, e: &ast::Expr, lp: Option<&LoopEnv>) -> Res<ExprId> {
        let a = &mut self.arena;
        let _ = a;
        Ok(match &e.kind {
            ExprKind::Number(v) => self.arena.constant(*v),
            ExprKind::Name(p) => self.name(inst, p, None, lp, e.span)?,
            ExprKind::Index(p, idx) => self.name(inst, p, Some(idx), lp, e.span)?,
            ExprKind::Unary(UnOp::Neg, x) => {
                let x = self.expr(inst, x, lp)?;
                self.arena.neg(x)
            }
            ExprKind::Unary(UnOp::Not, x) => {
                let x = self.expr(inst, x, lp)?;
                self.arena.not(x)
            }
            ExprKind::Binary(op, x, y) => {
                let x = self.expr(inst, x, lp)?;
                let y = self.expr(inst, y, lp)?;
                let a = &mut self.arena;
                match op {
                    BinOp::Add => a.add(x, y),
                    BinOp::Sub => a.sub(x, y),
                    BinOp::Mul => a.mul(x, y),
                    BinOp::Div => a.div(x, y),
                    BinOp::Pow => a.pow(x, y),
                    BinOp::Lt => a.cmp(CmpOp::Lt, x, y),
                    BinOp::Le => a.cmp(CmpOp::Le, x, y),
                    BinOp::Gt => a.cmp(CmpOp::Gt, x, y),
                    BinOp::Ge => a.cmp(CmpOp::Ge, x, y),
                    BinOp::Eq => a.cmp(CmpOp::Eq, x, y),
                    BinOp::Ne => a.cmp(CmpOp::Ne, x, y),
                    BinOp::And => a.and(x, y),
                    BinOp::Or => a.or(x, y),
                }
            }
            ExprKind::If(c, x, y) => {
                let c = self.expr(inst, c, lp)?;
                let x = self.expr(inst, x, lp)?;
                let y = self.expr(inst, y, lp)?;
                self.arena.select(c, x, y)
            }
            ExprKind::Call(f, args) => self.call(inst, f, args, lp, e.span)?,
            ExprKind::Sum(sum) => {
                if lp.is_some() {
                    return Err(self.err(
                        inst,
                        e.span,
                        "a `sum` cannot be nested inside a `for` loop or another `sum`",
                    ));
                }
                let size = self.loop_size(inst, &sum.range)?;
                let env = LoopEnv {
                    var: sum.range.var.name.clone(),
                    size,
                    cyclic: sum.range.cyclic,
                    binding: Binding::Loop(0),
                };
                let body = self.expr(inst, &sum.body, Some(&env))?;
                self.arena.sum(size, sum.range.cyclic, body)
            }
        })
    }

    fn call(
        &mut self,
        inst: usize,
        f: &ast::Ident,
        args: &[ast::Expr],
        lp: Option<&LoopEnv>,
        span: ast::Span,
    ) -> Res<ExprId> {
        if f.name == "delta" {
            if args.len() != 1 {
                return Err(self.err(inst, span, "`delta` takes one argument"));
            }
            // delta(X) = sum_j dX/dq_j * delta q_j over the coordinates X depends on.
            let x = self.expr(inst, &args[0], lp)?;
            let vars = self.arena.free_vars(x);
            let mut terms = Vec::new();
            for v in vars {
                if let Var::State(s) = v {
                    if self.states[s as usize].kind == StateKind::Coord {
                        let d = crate::diff::diff(&mut self.arena, x, v);
                        let sym = self.delta_sym(s);
                        let ds = self.arena.var(Var::Sym(sym));
                        terms.push(self.arena.mul(d, ds));
                    } else {
                        return Err(self.err(
                            inst,
                            args[0].span,
                            "`delta` may only be taken of generalized coordinates and expressions of them",
                        ));
                    }
                } else if matches!(v, Var::StateElem(..) | Var::Input(_) | Var::Time) {
                    return Err(self.err(
                        inst,
                        args[0].span,
                        "`delta` may only be taken of generalized coordinates and expressions of them",
                    ));
                }
            }
            return Ok(self.arena.add_all(terms));
        }
        if let Some(Sym::Table(id)) = self.instances[inst].names.get(&f.name).cloned() {
            let x = self.expr(inst, &args[0], lp)?;
            return Ok(self.arena.table(id, 0, x));
        }
        let mut xs = Vec::with_capacity(args.len());
        for a in args {
            xs.push(self.expr(inst, a, lp)?);
        }
        let func = match f.name.as_str() {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "asin" => Func::Asin,
            "acos" => Func::Acos,
            "atan" => Func::Atan,
            "atan2" => Func::Atan2,
            "sinh" => Func::Sinh,
            "cosh" => Func::Cosh,
            "tanh" => Func::Tanh,
            "exp" => Func::Exp,
            "ln" | "log" => Func::Ln,
            "log10" => Func::Log10,
            "sqrt" => Func::Sqrt,
            "abs" => Func::Abs,
            "sign" => Func::Sign,
            "floor" => Func::Floor,
            "mod" => {
                // mod(x, y) = x - y*floor(x/y): in [0, y) for y > 0, derivative 1 in x almost
                // everywhere and -floor(x/y) in y.
                if xs.len() != 2 {
                    return Err(self.err(inst, span, "`mod` takes two arguments: mod(x, y)"));
                }
                let q = self.arena.div(xs[0], xs[1]);
                let fl = self.arena.func(Func::Floor, vec![q]);
                let yf = self.arena.mul(xs[1], fl);
                return Ok(self.arena.sub(xs[0], yf));
            }
            "min" | "max" => {
                let func = if f.name == "min" { Func::Min } else { Func::Max };
                let mut acc = xs[0];
                for &x in &xs[1..] {
                    acc = self.arena.func(func, vec![acc, x]);
                }
                return Ok(acc);
            }
            "sat" => {
                if xs.len() != 3 {
                    return Err(self.err(inst, span, "`sat` takes three arguments: sat(x, lo, hi)"));
                }
                let lo = self.arena.func(Func::Max, vec![xs[0], xs[1]]);
                return Ok(self.arena.func(Func::Min, vec![lo, xs[2]]));
            }
            other => return Err(self.err(inst, f.span, format!("unknown function `{other}`"))),
        };
        Ok(self.arena.func(func, xs))
    }

    fn name(
        &mut self,
        inst: usize,
        p: &ast::Path,
        idx: Option<&ast::Expr>,
        lp: Option<&LoopEnv>,
        span: ast::Span,
    ) -> Res<ExprId> {
        // Component members resolve in the component with no loop binding.
        if p.parts.len() == 2 {
            let child = self.component_of(inst, p)?;
            let member = ast::Path { parts: vec![p.parts[1].clone()], span: p.parts[1].span };
            if idx.is_some() {
                return Err(self.err(
                    inst,
                    span,
                    "indexing a component's array from outside is not supported",
                ));
            }
            return self.name(child, &member, None, None, span);
        }
        let name = &p.parts[0].name;
        if let Some(l) = lp.filter(|l| &l.var == name) {
            if idx.is_some() {
                return Err(self.err(inst, span, "the loop variable cannot be indexed"));
            }
            return Ok(match l.binding {
                Binding::Loop(k) | Binding::At(Index::Loop(k)) => self.arena.var(Var::LoopIndexAt(k)),
                Binding::At(Index::Const(c)) => self.arena.constant(c as f64),
                Binding::At(Index::End(o)) => {
                    let n = self.arena.var(Var::Param(l.size));
                    let o = self.arena.constant(o as f64);
                    self.arena.add(n, o)
                }
            });
        }
        match name.as_str() {
            "pi" if !self.instances[inst].names.contains_key("pi") => {
                return Ok(self.arena.constant(std::f64::consts::PI))
            }
            "t" if !self.instances[inst].names.contains_key("t") => return Ok(self.arena.var(Var::Time)),
            _ => {}
        }
        let Some(sym) = self.instances[inst].names.get(name).cloned() else {
            // An input connected by the parent.
            if let Some(from) = self.instances[inst].connections.get(name).cloned() {
                let parent = self.instances[inst].parent.unwrap_or(0);
                let key = (inst, format!("<input>{name}"));
                if !self.in_progress.insert(key.clone()) {
                    return Err(self.err(
                        inst,
                        span,
                        format!("algebraic loop: the input `{name}` depends on itself"),
                    ));
                }
                let r = self.expr(parent, &from, None);
                self.in_progress.remove(&key);
                return r;
            }
            return Err(self.err(inst, span, format!("undefined name `{name}`")));
        };
        match sym {
            Sym::Param(id) => match (self.params[id as usize].size, idx) {
                (None, None) => Ok(self.arena.var(Var::Param(id))),
                (Some(size), Some(ix)) => {
                    let ix = self.index(inst, ix, size, lp)?;
                    Ok(self.arena.var(Var::ParamElem(id, ix)))
                }
                _ => Err(self.err(inst, span, format!("`{name}` is used with the wrong number of indices"))),
            },
            Sym::Input(id) => Ok(self.arena.var(Var::Input(id))),
            Sym::State(id) => match (self.states[id as usize].size, idx) {
                (None, None) => Ok(self.arena.var(Var::State(id))),
                (Some(size), Some(ix)) => {
                    let ix = self.index(inst, ix, size, lp)?;
                    Ok(self.arena.var(Var::StateElem(id, ix)))
                }
                _ => Err(self.err(inst, span, format!("`{name}` is used with the wrong number of indices"))),
            },
            Sym::Table(_) => {
                Err(self.err(inst, span, format!("the table `{name}` must be called: `{name}(x)`")))
            }
            Sym::Output(value) => self.let_value(inst, name, &LetRef { value, looped: None }, None, span),
            Sym::Discrete(d) => {
                if idx.is_some() {
                    return Err(self.err(
                        inst,
                        span,
                        format!("the discrete variable `{name}` is not an array"),
                    ));
                }
                Ok(self.arena.var(Var::Discrete(d)))
            }
            Sym::Let(l) => {
                let binding = match (&l.looped, idx) {
                    (None, None) => None,
                    (Some((_, size, _)), Some(ix)) => Some(match self.index(inst, ix, *size, lp)? {
                        Index::Loop(k) => {
                            // Shift relative to the running index of the current loop.
                            let base = match lp.map(|l| l.binding) {
                                Some(Binding::Loop(b)) => b,
                                _ => 0,
                            };
                            let _ = base;
                            Binding::Loop(k)
                        }
                        other => Binding::At(other),
                    }),
                    _ => {
                        return Err(self.err(
                            inst,
                            span,
                            format!("`{name}` is used with the wrong number of indices"),
                        ))
                    }
                };
                self.let_value(inst, name, &l, binding, span)
            }
        }
    }

    fn let_value(
        &mut self,
        inst: usize,
        name: &str,
        l: &LetRef,
        binding: Option<Binding>,
        span: ast::Span,
    ) -> Res<ExprId> {
        let key = (inst, name.to_string(), binding);
        if let Some(&e) = self.let_memo.get(&key) {
            return Ok(e);
        }
        let guard = (inst, name.to_string());
        if !self.in_progress.insert(guard.clone()) {
            return Err(self.err(inst, span, format!("cyclic definition: `{name}` depends on itself")));
        }
        let r = match (&l.looped, binding) {
            (Some((var, size, cyclic)), Some(b)) => {
                let env = LoopEnv { var: var.clone(), size: *size, cyclic: *cyclic, binding: b };
                self.expr_shifted(inst, &l.value, &env)
            }
            _ => self.expr(inst, &l.value, None),
        };
        self.in_progress.remove(&guard);
        let e = r?;
        self.let_memo.insert(key, e);
        Ok(e)
    }

    /// Lowers an indexed let's body with the loop variable bound to `env.binding`. Loop-relative
    /// references are lowered at offset zero and then shifted, so one body serves every offset.
    fn expr_shifted(&mut self, inst: usize, e: &ast::Expr, env: &LoopEnv) -> Res<ExprId> {
        match env.binding {
            Binding::Loop(0) | Binding::At(_) => self.expr(inst, e, Some(env)),
            Binding::Loop(k) => {
                let base_env = LoopEnv { binding: Binding::Loop(0), ..env.clone() };
                let base = self.let_base(inst, e, &base_env)?;
                let sizes: HashMap<u32, u32> = HashMap::new();
                let _ = sizes;
                let cyclic = env.cyclic;
                let states = &self.states;
                let params = &self.params;
                let mut bad = false;
                let shifted = self.arena.substitute(base, &mut |a: &mut Arena, v: Var| match v {
                    Var::StateElem(s, Index::Loop(o)) => {
                        if !cyclic && o + k != 0 {
                            bad = true;
                        }
                        let _ = states;
                        Some(a.var(Var::StateElem(s, Index::Loop(o + k))))
                    }
                    Var::ParamElem(p, Index::Loop(o)) => {
                        if !cyclic && o + k != 0 {
                            bad = true;
                        }
                        let _ = params;
                        Some(a.var(Var::ParamElem(p, Index::Loop(o + k))))
                    }
                    Var::LoopIndexAt(o) => Some(a.var(Var::LoopIndexAt(o + k))),
                    _ => None,
                });
                if bad {
                    return Err(self.err(
                        inst,
                        e.span,
                        "index out of range: the shifted reference leaves 1..n in a loop that is not cyclic",
                    ));
                }
                Ok(shifted)
            }
        }
    }

    fn let_base(&mut self, inst: usize, e: &ast::Expr, env: &LoopEnv) -> Res<ExprId> {
        self.expr(inst, e, Some(env))
    }

    fn finish(self) -> FlatModel {
        let root = &self.program.models[self.program.root];
        let origin = {
            let (line, _) = self.program.sources.line_col(root.file, root.model.span.start);
            Origin { file: self.program.sources.path(root.file).display().to_string(), line }
        };
        FlatModel {
            name: root.model.name.name.clone(),
            doc: root.model.doc.clone().unwrap_or_default(),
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
