//! Expressions: arithmetic, built-in functions, tables and `delta`, names (with component members,
//! connected inputs, loop variables and lets substituted where they are used), and the shifting of
//! an indexed let's body to another offset.

use model_dsl::ast::{BinOp, ExprKind, UnOp};

use super::*;
use crate::expr::{CmpOp, Func};

impl<'p> Flattener<'p> {
    /// The virtual displacement symbol of coordinate state `q`.
    pub(super) fn delta_sym(&mut self, q: u32) -> u32 {
        if let Some(i) = self.delta_syms.iter().position(|&s| s == q) {
            return lagrange::DELTA_BASE + i as u32;
        }
        self.delta_syms.push(q);
        self.lagrangian.delta_of.push((q, lagrange::DELTA_BASE + self.delta_syms.len() as u32 - 1));
        lagrange::DELTA_BASE + self.delta_syms.len() as u32 - 1
    }

    pub(super) fn expr(&mut self, inst: usize, e: &ast::Expr, lp: Option<&LoopEnv>) -> Res<ExprId> {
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

    pub(super) fn call(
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
        if let Some(Sym::Table(id)) = self.instances[inst].ids.get(&f.name).cloned() {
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

    pub(super) fn name(
        &mut self,
        inst: usize,
        p: &ast::Path,
        idx: Option<&ast::Expr>,
        lp: Option<&LoopEnv>,
        span: ast::Span,
    ) -> Res<ExprId> {
        // Component members resolve in the component with no loop binding; deeper than one
        // level, the checks allowed parameters only.
        if let Some((last, comps)) = p.parts.split_last().filter(|(_, c)| !c.is_empty()) {
            let comps: Vec<String> = comps.iter().map(|c| c.name.clone()).collect();
            let child = self.walk(inst, &comps);
            let member = ast::Path { parts: vec![last.clone()], span: last.span };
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
            "pi" if !self.instances[inst].ids.contains_key("pi") => {
                return Ok(self.arena.constant(std::f64::consts::PI))
            }
            "t" if !self.instances[inst].ids.contains_key("t") => return Ok(self.arena.var(Var::Time)),
            _ => {}
        }
        let Some(sym) = self.instances[inst].ids.get(name).cloned() else {
            // An input connected by the parent.
            if let Some((from, parent)) = self.instances[inst].connections.get(name).cloned() {
                let key = (inst, format!("<input>{name}"));
                if !self.in_progress.insert(key.clone()) {
                    return Err(self.err(
                        inst,
                        span,
                        format!("algebraic loop: the input `{name}` depends on itself"),
                    ));
                }
                let r = self.expr(parent, from, None);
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
                        Index::Loop(k) => Binding::Loop(k),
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

    pub(super) fn let_value(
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
                self.expr_shifted(inst, l.value, &env)
            }
            _ => self.expr(inst, l.value, None),
        };
        self.in_progress.remove(&guard);
        let e = r?;
        self.let_memo.insert(key, e);
        Ok(e)
    }

    /// Lowers an indexed let's body with the loop variable bound to `env.binding`. Loop-relative
    /// references are lowered at offset zero and then shifted, so one body serves every offset.
    pub(super) fn expr_shifted(&mut self, inst: usize, e: &ast::Expr, env: &LoopEnv) -> Res<ExprId> {
        match env.binding {
            Binding::Loop(0) | Binding::At(_) => self.expr(inst, e, Some(env)),
            Binding::Loop(k) => {
                let base_env = LoopEnv { binding: Binding::Loop(0), ..env.clone() };
                let base = self.expr(inst, e, Some(&base_env))?;
                let cyclic = env.cyclic;
                let mut bad = false;
                let shifted = self.arena.substitute(base, &mut |a: &mut Arena, v: Var| match v {
                    Var::StateElem(s, Index::Loop(o)) => {
                        if !cyclic && o + k != 0 {
                            bad = true;
                        }
                        Some(a.var(Var::StateElem(s, Index::Loop(o + k))))
                    }
                    Var::ParamElem(p, Index::Loop(o)) => {
                        if !cyclic && o + k != 0 {
                            bad = true;
                        }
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
}
