//! Constants and indices: parameter defaults and other constant values, array sizes (a literal size
//! becomes a hidden parameter), loop ranges, and the linear index forms `i + K`, `K` and `n - K`
//! resolved against an array's size.

use model_dsl::ast::{BinOp, ExprKind, UnOp};

use super::*;

impl<'p> Flattener<'p> {
    pub(super) fn size_param(&mut self, inst: usize, s: &ast::Size) -> Res<u32> {
        match s {
            ast::Size::Param(id) => match self.instances[inst].ids.get(&id.name) {
                Some(Sym::Param(p)) => {
                    // Checked where the array names it (or, while defaults are still being
                    // computed, as soon as they are), so that nothing is ever allocated for a size
                    // no run could use.
                    let p = *p;
                    match self.param_values.borrow()[p as usize] {
                        ParamValue::Done(v) => self.check_size(inst, id.span, &id.name, v)?,
                        _ => self.size_checks.push((inst, id.span, id.name.clone(), p)),
                    }
                    Ok(p)
                }
                _ => Err(self.err(
                    inst,
                    id.span,
                    format!("the size `{}` must be a parameter declared before it", id.name),
                )),
            },
            ast::Size::Literal(v, span) => {
                afc_runtime::check_size(&v.to_string(), *v as f64)
                    .map_err(|e| self.err(inst, *span, format!("the size of this array: {e}")))?;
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
                    derived: Vec::new(),
                    range: None,
                    origin: self.origin(inst, *span),
                });
                self.param_values.borrow_mut().push(ParamValue::Done(*v as f64));
                Ok(id)
            }
        }
    }

    pub(super) fn loop_size(&mut self, inst: usize, f: &ast::ForBlock) -> Res<u32> {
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

    fn check_size(&self, inst: usize, span: ast::Span, name: &str, v: f64) -> Res<()> {
        afc_runtime::check_size(name, v)
            .map_err(|e| self.err(inst, span, format!("the size of this array: {e}")))
    }

    /// The default of parameter `id`, computed now if it was not yet. `inst` and `span` are where
    /// it is used, for the message when a default depends on itself.
    pub(super) fn param_value(&self, id: u32, inst: usize, span: ast::Span) -> Res<f64> {
        let state = self.param_values.borrow()[id as usize];
        let (value, scope) = match state {
            ParamValue::Done(v) => return Ok(v),
            ParamValue::InProgress => {
                let cycle = self.cycle_through(id);
                return Err(self.err(
                    inst,
                    span,
                    format!("the default of `{}` depends on itself: {cycle}", self.params[id as usize].name),
                ));
            }
            ParamValue::Pending { value, scope, .. } => (value, scope),
        };
        self.param_values.borrow_mut()[id as usize] = ParamValue::InProgress;
        self.eval_stack.borrow_mut().push(id);
        // The reads of this default are its own, apart from those of the default that uses it.
        let outer = std::mem::take(&mut *self.const_reads.borrow_mut());
        let result = self.const_eval(scope, value);
        let mut reads = std::mem::replace(&mut *self.const_reads.borrow_mut(), outer);
        self.eval_stack.borrow_mut().pop();
        let v = result?;
        reads.sort_unstable();
        reads.dedup();
        self.derived_from.borrow_mut().extend(reads.into_iter().map(|r| (r, id)));
        self.param_values.borrow_mut()[id as usize] = ParamValue::Done(v);
        Ok(v)
    }

    /// The parameters being computed, as the chain `` `a` -> `b` -> `a` `` that closes at `id`.
    fn cycle_through(&self, id: u32) -> String {
        let stack = self.eval_stack.borrow();
        let start = stack.iter().position(|&p| p == id).unwrap_or(0);
        let mut names: Vec<String> =
            stack[start..].iter().map(|&p| format!("`{}`", self.params[p as usize].name)).collect();
        names.push(format!("`{}`", self.params[id as usize].name));
        names.join(" -> ")
    }

    /// Computes every parameter's default in id order, then records what each was derived from and
    /// checks the sizes and declared ranges that needed the values.
    pub(super) fn compute_params(&mut self, ranges: Vec<super::instances::PendingRange<'p>>) -> Res<()> {
        for id in 0..self.params.len() as u32 {
            let inst = match self.param_values.borrow()[id as usize] {
                ParamValue::Pending { inst, .. } => inst,
                _ => continue,
            };
            let span = self.model_of(inst).syntax.span;
            self.param_value(id, inst, span)?;
        }
        // The values stay in `param_values` too: inputs' defaults, tables and initial values of
        // discrete variables are computed after this, through `const_eval`.
        for (id, v) in self.param_values.borrow().iter().enumerate() {
            let ParamValue::Done(v) = *v else { unreachable!("every default was computed") };
            self.params[id].default = v;
        }
        for (read, by) in self.derived_from.take() {
            let name = self.params[by as usize].name.clone();
            self.params[read as usize].derived.push(name);
        }
        for (inst, span, name, p) in std::mem::take(&mut self.size_checks) {
            self.check_size(inst, span, &name, self.params[p as usize].default)?;
        }
        for r in ranges {
            let range = self.param_range(r.inst, r.range)?;
            let (value, name) = (self.params[r.param as usize].default, &self.params[r.param as usize].name);
            // A default outside the range is an error of the model file, not of a run.
            if !range.contains(value) {
                let from = if r.set { " (the value a `set`, modifier or variant gave it)" } else { "" };
                return Err(self.err(
                    r.inst,
                    r.name,
                    format!("the default of `{name}` is {value}{from}, outside its admissible range {range}"),
                ));
            }
            self.params[r.param as usize].range = Some(range);
        }
        Ok(())
    }

    /// The bounds of a declared range, as constants; they are fixed when the model is compiled and
    /// do not make the parameters they read structural.
    pub(super) fn param_range(&self, inst: usize, r: &ast::Range) -> Res<afc_runtime::ParamRange> {
        let bound = |b: &Option<ast::Expr>, inf: f64| match b {
            Some(e) => self.const_eval(inst, e),
            None => Ok(inf),
        };
        let reads = self.const_reads.borrow().len();
        let range = afc_runtime::ParamRange {
            lo: bound(&r.lo, f64::NEG_INFINITY)?,
            lo_closed: r.lo_closed,
            hi: bound(&r.hi, f64::INFINITY)?,
            hi_closed: r.hi_closed,
        };
        self.const_reads.borrow_mut().truncate(reads);
        if range.lo.is_nan() || range.hi.is_nan() || range.lo > range.hi {
            return Err(self.err(inst, r.span, format!("the range {range} is empty")));
        }
        Ok(range)
    }

    /// A constant expression: numbers, `pi` and other parameters' defaults.
    pub(super) fn const_eval(&self, inst: usize, e: &ast::Expr) -> Res<f64> {
        let v = match &e.kind {
            ExprKind::Number(v) => *v,
            ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == "pi" => std::f64::consts::PI,
            ExprKind::Name(p) => {
                // `P`, or a component's parameter at any depth, `motor.em.T_FL`: the checks made
                // sure that the path exists.
                let (name, comps) = p.parts.split_last().expect("a name has a part");
                let comps: Vec<String> = comps.iter().map(|c| c.name.clone()).collect();
                let at = if comps.is_empty() { inst } else { self.walk(inst, &comps) };
                match self.instances[at].ids.get(&name.name) {
                    Some(Sym::Param(id)) => {
                        let v = self.param_value(*id, inst, e.span)?;
                        self.const_reads.borrow_mut().push(*id);
                        v
                    }
                    _ => {
                        return Err(self.err(
                            inst,
                            e.span,
                            "expected a constant: a number or a parameter declared before this one",
                        ))
                    }
                }
            }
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
    pub(super) fn lin(&self, inst: usize, e: &ast::Expr, lp: Option<&LoopEnv>) -> Res<Lin> {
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
                match self.instances[inst].ids.get(name) {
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
    pub(super) fn index(&self, inst: usize, e: &ast::Expr, size: u32, lp: Option<&LoopEnv>) -> Res<Index> {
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
}
