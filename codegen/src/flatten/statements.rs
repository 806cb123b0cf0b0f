//! Statements: equations and initial values (in loops too), indexed and root outputs, and the
//! Lagrangian terms of every instance.

use model_dsl::sema::{Definition, MemberRef, Statement};

use super::*;

impl<'p> Flattener<'p> {
    /// The second pass: equations, initial values, outputs and Lagrangian terms of every instance.
    pub(super) fn lower_statements(&mut self) -> Res<()> {
        for inst in 0..self.instances.len() {
            for statement in &self.model_of(inst).statements {
                self.lower_statement(inst, statement, None)?;
            }
        }
        self.lower_array_outputs()?;
        // Root outputs (a variant's are its base's).
        let root = self.declaring(0);
        for (name, d) in self.model_of(root).declarations() {
            if let Definition::Output { decl, value, lp: None, base } = d.definition {
                let expr = self.expr(root, value, None)?;
                // Computed from the parameters during the run, as a let of them would be, so a
                // parameter a base uses can still be changed at run time.
                let base = base.map(|b| self.expr(root, b, None)).transpose()?;
                self.outputs.push(OutputInfo {
                    name: name.to_string(),
                    unit: unit_text(&decl.unit),
                    doc: decl.doc.clone().unwrap_or_default(),
                    expr,
                    base,
                    origin: self.origin(root, decl.span),
                });
            }
        }
        Ok(())
    }

    /// Indexed outputs of every instance, named by their path (`chain.T_link`): a composed model
    /// cannot index a component's array from outside, so a component's profiles reach the simulator
    /// this way.
    fn lower_array_outputs(&mut self) -> Res<()> {
        for inst in 0..self.instances.len() {
            let model = self.model_of(inst);
            let prefix = self.instances[inst].prefix.clone();
            for statement in &model.statements {
                let Statement::For { block: f, .. } = statement else { continue };
                let size = self.loop_size(inst, f)?;
                let env =
                    LoopEnv { var: f.var.name.clone(), size, cyclic: f.cyclic, binding: Binding::Loop(0) };
                for (name, d) in model.declarations() {
                    let Definition::Output { decl, value, lp: Some(lp), .. } = d.definition else { continue };
                    if !std::ptr::eq(lp, *f) {
                        continue;
                    }
                    let expr = self.expr(inst, value, Some(&env))?;
                    self.array_outputs.push(ArrayOutputInfo {
                        name: format!("{prefix}{name}"),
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
        Ok(())
    }

    /// The state an equation is for: one of this instance's (`der(x)`) or of a component's
    /// (`init comp.x = ..` sets a component's state from its parent).
    fn state_of(&self, inst: usize, target: &MemberRef) -> Res<u32> {
        match self.instances[self.scope_of(inst, target)].ids.get(&target.name) {
            Some(Sym::State(s)) => Ok(*s),
            _ => Err(self.err(inst, target.span, format!("`{}` is not a state", target.name))),
        }
    }

    /// Initial values are evaluated before the run: they may use parameters, not states or inputs.
    pub(super) fn check_initial(&self, inst: usize, e: ExprId, span: ast::Span) -> Res<()> {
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

    fn lower_statement(
        &mut self,
        inst: usize,
        statement: &'p Statement<'p>,
        lp: Option<&LoopEnv>,
    ) -> Res<()> {
        match statement {
            Statement::StateInit { decl, value } => {
                let own = MemberRef { component: None, name: decl.name.name.clone(), span: decl.span };
                let s = self.state_of(inst, &own)?;
                let rhs = self.expr(inst, value, None)?;
                self.check_initial(inst, rhs, value.span)?;
                self.inits.push(Equation { state: s, rhs, origin: self.origin(inst, decl.span) });
            }
            Statement::Der { state, value, span } | Statement::Init { state, value, span } => {
                let is_der = matches!(statement, Statement::Der { .. });
                let s = self.state_of(inst, state)?;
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
            Statement::When(w) => self.lower_when(inst, w)?,
            Statement::For { block: f, body } => {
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
                for statement in body {
                    self.lower_statement(inst, statement, Some(&env))?;
                }
            }
            Statement::Lagrangian(lag) => self.lower_lagrangian(inst, lag)?,
        }
        Ok(())
    }

    /// Adds an instance's Lagrangian terms to the sum handed to [`lagrange::derive`]; a coordinate
    /// merged with an earlier one by `rigid` is that one.
    fn lower_lagrangian(&mut self, inst: usize, lag: &'p ast::Lagrangian) -> Res<()> {
        for c in &lag.coords {
            let Some(Sym::State(q)) = self.instances[inst].ids.get(&c.coord.name).cloned() else {
                continue;
            };
            let Some(Sym::State(w)) = self.instances[inst].ids.get(&c.speed.name).cloned() else {
                continue;
            };
            if !self.lagrangian.coords.iter().any(|cd| cd.q == q) {
                self.lagrangian.coords.push(lagrange::CoordRef { q, w, origin: self.origin(inst, c.span) });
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
            let Some(Sym::State(qs)) = self.instances[inst].ids.get(&q.name).cloned() else {
                return Err(self.err(inst, q.span, "expected a generalized coordinate"));
            };
            let x = self.expr(inst, e, None)?;
            self.lagrangian.forces.push((qs, x));
        }
        self.lagrangian.span_origin.get_or_insert(self.origin(inst, lag.span));
        self.lagrangian.file.get_or_insert((self.file_of(inst), lag.span));
        Ok(())
    }
}
