//! Discrete logic: `when` blocks become events, and `held` timers hidden discrete variables.

use model_dsl::ast::{BinOp, ExprKind};

use super::*;

impl<'p> Flattener<'p> {
    /// Lowers a `when` block into events (see [`crate::ir`]): one per comparison of the condition,
    /// and for `held(COND, DURATION)` a hidden discrete with the time since which `COND` has held,
    /// events that start and stop it, and the timer event `t - since - DURATION`.
    pub(super) fn lower_when(&mut self, inst: usize, w: &ast::When) -> Res<()> {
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
            let Some(Sym::Discrete(d)) = self.instances[inst].ids.get(&target.name).cloned() else {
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
}
