//! The component tree and the global ids: every instance of a model, and every declaration of every
//! instance numbered in the flat model's layout (scalar states and coordinates first, in declaration
//! order, then parameters, inputs, tables and discrete variables, then array states).

use model_dsl::sema::{Definition, MemberRef, Statement};

use super::*;
use crate::table::{Interp, TableData};

/// The generalized coordinates of all instances and the rigid connections between them, as a
/// union-find forest: the earliest declaration of a merged shaft is its representative.
struct Shafts<'p> {
    /// Each coordinate with the instance declaring it.
    coords: Vec<(usize, &'p ast::Coord)>,
    parent: Vec<usize>,
}

impl<'p> Shafts<'p> {
    fn find(&mut self, i: usize) -> usize {
        let mut r = i;
        while self.parent[r] != r {
            r = self.parent[r];
        }
        self.parent[i] = r;
        r
    }

    fn position(&self, inst: usize, coord: &str) -> Option<usize> {
        self.coords.iter().position(|(i, c)| *i == inst && c.coord.name == coord)
    }

    fn join(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        self.parent[hi] = lo;
    }
}

/// A parameter's declared range, checked once its default is known.
pub(super) struct PendingRange<'p> {
    pub(super) param: u32,
    pub(super) inst: usize,
    pub(super) range: &'p ast::Range,
    /// The span of the parameter's name, where a default outside the range is reported.
    pub(super) name: ast::Span,
    /// Whether the default came from a `set`, a modifier or a variant.
    pub(super) set: bool,
}

/// A state declared as an array, allocated after every scalar state.
struct ArrayState<'p> {
    inst: usize,
    info: StateInfo,
    name: String,
    size: &'p ast::Size,
}

/// The components replaced by `redeclare` below an instance, by their path of component names from
/// it, each with the index of the model that replaces it.
pub(super) type Replacements = BTreeMap<Vec<String>, usize>;

impl<'p> Flattener<'p> {
    /// Instantiates a model and, depth first, its components; returns the instance's id. `outer`
    /// holds the replacements the enclosing models wrote for components below this instance; they
    /// win over the model's own, as the outermost new default does.
    pub(super) fn make_instance(&mut self, model: usize, prefix: String, outer: &Replacements) -> usize {
        let id = self.instances.len();
        self.instances.push(Instance {
            prefix: prefix.clone(),
            model,
            components: BTreeMap::new(),
            connections: HashMap::new(),
            sets: HashMap::new(),
            base: None,
            ids: HashMap::new(),
        });
        let checked = self.model_of(id);
        let mut replaced: Replacements =
            checked.redeclares.iter().map(|r| (r.path.clone(), r.model_index)).collect();
        if let Some(base) = &checked.base {
            replaced.extend(base.redeclares.iter().map(|r| (r.path.clone(), r.model_index)));
        }
        replaced.extend(outer.iter().map(|(path, model)| (path.clone(), *model)));
        if let Some(base) = &checked.base {
            // The base is instantiated under the variant's own prefix: its names are the variant's.
            let b = self.make_instance(base.model_index, prefix.clone(), &replaced);
            self.instances[id].base = Some(b);
            for m in &base.modifiers {
                let target = self.walk(b, &m.components);
                self.instances[target].sets.insert(m.param.clone(), (m.value, id));
            }
        }
        for c in &checked.components {
            let model = replaced.get(std::slice::from_ref(&c.name)).copied().unwrap_or(c.model_index);
            let below: Replacements = replaced
                .iter()
                .filter(|(path, _)| path.len() > 1 && path[0] == c.name)
                .map(|(path, model)| (path[1..].to_vec(), *model))
                .collect();
            let child = self.make_instance(model, format!("{prefix}{}.", c.name), &below);
            self.instances[id].components.insert(c.name.clone(), child);
        }
        for c in &checked.connections {
            let child = self.component(id, &c.component);
            self.instances[child].connections.insert(c.input.clone(), (c.from, id));
        }
        // After the components, which applied their own sets: the outermost new default wins.
        for s in &checked.sets {
            let target = self.walk(id, &s.components);
            self.instances[target].sets.insert(s.param.clone(), (s.value, id));
        }
        id
    }

    /// The instance that holds what `inst` declares: `inst` itself, or for a variant its base's.
    pub(super) fn declaring(&self, mut inst: usize) -> usize {
        while let Some(base) = self.instances[inst].base {
            inst = base;
        }
        inst
    }

    /// The instance of a component of `inst`; the checks made sure that it exists.
    pub(super) fn component(&self, inst: usize, name: &str) -> usize {
        let inst = self.declaring(inst);
        self.declaring(self.instances[inst].components[name])
    }

    /// The instance at a path of component names below `inst`.
    pub(super) fn walk(&self, inst: usize, path: &[String]) -> usize {
        path.iter().fold(self.declaring(inst), |at, name| self.component(at, name))
    }

    /// The instance that declares a member: `inst` itself, or one of its components.
    pub(super) fn scope_of(&self, inst: usize, member: &MemberRef) -> usize {
        match &member.component {
            Some(c) => self.component(inst, c),
            None => inst,
        }
    }

    /// Gives every declaration of every instance its global id, states in layout order.
    pub(super) fn allocate(&mut self) -> Res<()> {
        let mut shafts = self.shafts();
        let arrays = self.allocate_states(&mut shafts);
        // Every parameter of every instance is numbered before any default is computed, since a
        // default may use a parameter of a component declared further on.
        let mut ranges = Vec::new();
        for inst in 0..self.instances.len() {
            self.allocate_params(inst, &mut ranges)?;
        }
        self.compute_params(ranges)?;
        for inst in 0..self.instances.len() {
            self.allocate_values(inst)?;
        }
        self.allocate_arrays(arrays)?;
        for s in self.states.iter().filter_map(|s| s.size).collect::<Vec<_>>() {
            self.params[s as usize].is_size = true;
        }
        for p in self.params.iter().filter_map(|p| p.size).collect::<Vec<_>>() {
            self.params[p as usize].is_size = true;
        }
        Ok(())
    }

    /// The coordinates of all instances, joined by the `rigid` items.
    fn shafts(&self) -> Shafts<'p> {
        let mut coords = Vec::new();
        for inst in 0..self.instances.len() {
            for (_, d) in self.model_of(inst).declarations() {
                if let Definition::Coord(c) = d.definition {
                    coords.push((inst, c));
                }
            }
        }
        let mut shafts = Shafts { parent: (0..coords.len()).collect(), coords };
        for inst in 0..self.instances.len() {
            for rigid in &self.model_of(inst).rigid {
                let ids: Vec<usize> = rigid
                    .iter()
                    .filter_map(|member| shafts.position(self.scope_of(inst, member), &member.name))
                    .collect();
                for w in ids.windows(2) {
                    shafts.join(w[0], w[1]);
                }
            }
        }
        shafts
    }

    /// Allocates the scalar states (plain states and coordinates with their speeds, in declaration
    /// order) and binds every coordinate and speed name, merged ones too; returns the array states.
    fn allocate_states(&mut self, shafts: &mut Shafts<'p>) -> Vec<ArrayState<'p>> {
        let mut scalar: Vec<(usize, StateInfo, Option<String>)> = Vec::new();
        let mut arrays = Vec::new();
        let mut coord_state: HashMap<usize, (usize, usize)> = HashMap::new();
        for inst in 0..self.instances.len() {
            let prefix = self.instances[inst].prefix.clone();
            for (name, d) in self.model_of(inst).declarations() {
                match d.definition {
                    Definition::State { decl, .. } => {
                        let info = StateInfo {
                            name: format!("{prefix}{name}"),
                            unit: unit_text(&decl.unit),
                            doc: decl.doc.clone().unwrap_or_default(),
                            size: None,
                            kind: StateKind::Plain,
                            origin: self.origin(inst, decl.span),
                        };
                        match &decl.size {
                            Some(size) => {
                                arrays.push(ArrayState { inst, info, name: name.to_string(), size })
                            }
                            None => scalar.push((inst, info, Some(name.to_string()))),
                        }
                    }
                    Definition::Coord(c) => {
                        let k = shafts.position(inst, &c.coord.name).unwrap_or(0);
                        if shafts.find(k) != k {
                            continue;
                        }
                        let origin = self.origin(inst, c.span);
                        coord_state.insert(k, (scalar.len(), scalar.len() + 1));
                        let state = |name: &ast::Ident, unit: String, kind, origin| StateInfo {
                            name: format!("{prefix}{}", name.name),
                            unit,
                            doc: c.doc.clone().unwrap_or_default(),
                            size: None,
                            kind,
                            origin,
                        };
                        scalar.push((
                            inst,
                            state(&c.coord, unit_text(&c.unit), StateKind::Coord, origin.clone()),
                            None,
                        ));
                        scalar.push((
                            inst,
                            state(&c.speed, speed_unit(&c.unit), StateKind::Speed, origin),
                            None,
                        ));
                    }
                    _ => {}
                }
            }
        }
        for k in 0..shafts.coords.len() {
            let (inst, c) = shafts.coords[k];
            let (qs, ws) = coord_state[&shafts.find(k)];
            self.instances[inst].ids.insert(c.coord.name.clone(), Sym::State(qs as u32));
            self.instances[inst].ids.insert(c.speed.name.clone(), Sym::State(ws as u32));
        }
        for (i, (inst, info, name)) in scalar.into_iter().enumerate() {
            if let Some(name) = name {
                self.instances[inst].ids.insert(name, Sym::State(i as u32));
            }
            self.states.push(info);
        }
        arrays
    }

    /// Numbers the parameters of an instance, with their defaults still to be computed; `ranges`
    /// gets each declared range, to be checked once the defaults are known.
    fn allocate_params(&mut self, inst: usize, ranges: &mut Vec<PendingRange<'p>>) -> Res<()> {
        let prefix = self.instances[inst].prefix.clone();
        for (name, d) in self.model_of(inst).declarations() {
            let Definition::Param { decl, default, range } = d.definition else { continue };
            let (value, scope) = self.instances[inst].sets.get(name).copied().unwrap_or((default, inst));
            let size = match &decl.size {
                None => None,
                Some(s) => Some(self.size_param(inst, s)?),
            };
            let id = self.params.len() as u32;
            if let Some(range) = range {
                ranges.push(PendingRange {
                    param: id,
                    inst,
                    range,
                    name: decl.name.span,
                    set: scope != inst,
                });
            }
            self.params.push(ParamInfo {
                name: format!("{prefix}{name}"),
                unit: unit_text(&decl.unit),
                doc: decl.doc.clone().unwrap_or_default(),
                default: f64::NAN,
                size,
                is_size: false,
                derived: Vec::new(),
                range: None,
                origin: self.origin(inst, decl.span),
            });
            self.param_values.borrow_mut().push(ParamValue::Pending { value, scope, inst });
            self.instances[inst].ids.insert(name.to_string(), Sym::Param(id));
        }
        Ok(())
    }

    /// Allocates the inputs, tables and discrete variables of an instance and binds its lets and
    /// outputs; its parameters have their ids and defaults already.
    fn allocate_values(&mut self, inst: usize) -> Res<()> {
        let prefix = self.instances[inst].prefix.clone();
        let model = self.model_of(inst);
        for (name, d) in model.declarations() {
            let sym = match d.definition {
                Definition::Input { decl, default } => {
                    if self.instances[inst].connections.contains_key(name) {
                        continue;
                    }
                    let value = self.const_eval(inst, default)?;
                    self.inputs.push(InputInfo {
                        name: format!("{prefix}{name}"),
                        unit: unit_text(&decl.unit),
                        doc: decl.doc.clone().unwrap_or_default(),
                        default: value,
                        origin: self.origin(inst, decl.span),
                    });
                    Sym::Input(self.inputs.len() as u32 - 1)
                }
                Definition::Table(t) => {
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
                    self.tables.push(TableInfo {
                        name: format!("{prefix}{name}"),
                        data,
                        origin: self.origin(inst, t.span),
                    });
                    Sym::Table(self.tables.len() as u32 - 1)
                }
                Definition::Let { value, lp: None } => Sym::Let(LetRef { value, looped: None }),
                Definition::Output { value, lp: None, .. } => Sym::Output(value),
                Definition::Discrete { decl, init } => {
                    let value = self.const_eval(inst, init)?;
                    self.discretes.push(DiscreteInfo {
                        name: format!("{prefix}{name}"),
                        unit: unit_text(&decl.unit),
                        doc: decl.doc.clone().unwrap_or_default(),
                        init: value,
                        hidden: false,
                        origin: self.origin(inst, decl.span),
                    });
                    Sym::Discrete(self.discretes.len() as u32 - 1)
                }
                _ => continue,
            };
            self.instances[inst].ids.insert(name.to_string(), sym);
        }
        // Lets inside loops, which need the loop's size.
        for statement in &model.statements {
            let Statement::For { block, .. } = statement else { continue };
            let size = self.loop_size(inst, block)?;
            for (name, d) in model.declarations() {
                if let Definition::Let { value, lp: Some(lp) } = d.definition {
                    if std::ptr::eq(lp, *block) {
                        let looped = Some((block.var.name.clone(), size, block.cyclic));
                        self.instances[inst].ids.insert(name.to_string(), Sym::Let(LetRef { value, looped }));
                    }
                }
            }
        }
        Ok(())
    }

    /// Allocates the array states after all scalar states.
    fn allocate_arrays(&mut self, arrays: Vec<ArrayState<'p>>) -> Res<()> {
        for ArrayState { inst, mut info, name, size } in arrays {
            info.size = Some(self.size_param(inst, size)?);
            self.states.push(info);
            self.instances[inst].ids.insert(name, Sym::State(self.states.len() as u32 - 1));
        }
        Ok(())
    }
}
