//! The readable form of a flat model: what `afc model show` prints and the snapshot tests hold.

use std::fmt::Write;

use crate::display::display;
use crate::expr::{Index, Var};
use crate::ir::{FlatModel, StateKind};

fn index_text(idx: Index, size: &str) -> String {
    match idx {
        Index::Loop(0) => "i".into(),
        Index::Loop(k) if k > 0 => format!("i+{k}"),
        Index::Loop(k) => format!("i-{}", -k),
        Index::Const(c) => c.to_string(),
        Index::End(0) => size.to_string(),
        Index::End(o) if o > 0 => format!("{size}+{o}"),
        Index::End(o) => format!("{size}-{}", -o),
    }
}

/// The name of a variable as the model file writes it.
pub fn var_name(model: &FlatModel, v: Var) -> String {
    match v {
        Var::Time => "t".into(),
        Var::Param(p) => model.params[p as usize].name.clone(),
        Var::ParamElem(p, idx) => {
            let info = &model.params[p as usize];
            let size = info.size.map(|s| model.params[s as usize].name.clone()).unwrap_or_default();
            format!("{}[{}]", info.name, index_text(idx, &size))
        }
        Var::Input(i) => model.inputs[i as usize].name.clone(),
        Var::State(s) => model.states[s as usize].name.clone(),
        Var::StateElem(s, idx) => {
            let info = &model.states[s as usize];
            let size = info.size.map(|s| model.params[s as usize].name.clone()).unwrap_or_default();
            format!("{}[{}]", info.name, index_text(idx, &size))
        }
        Var::LoopIndex => "i".into(),
        Var::LoopIndexAt(0) => "i".into(),
        Var::LoopIndexAt(k) => format!("wrap(i{k:+})"),
        Var::Sym(k) => format!("_s{k}"),
        Var::Discrete(d) => model.discretes[d as usize].name.clone(),
        Var::Sum(k) => {
            let info = model.arena.sum_info(k);
            let body = crate::display::display(&model.arena, info.body, &|v| var_name(model, v));
            let cyclic = if info.cyclic { " cyclic" } else { "" };
            format!("sum(i in 1..{}{cyclic}, {body})", model.params[info.size as usize].name)
        }
    }
}

/// Parameters, inputs, states, discrete variables, outputs, the derived first-order equations and
/// the events (the last two sections only when the model has discrete variables).
pub fn show(model: &FlatModel) -> String {
    let name = |v: Var| var_name(model, v);
    let mut s = String::new();
    let _ = writeln!(s, "model {} ({})", model.name, model.origin);
    if !model.doc.is_empty() {
        let _ = writeln!(s, "  {}", model.doc);
    }
    let _ = writeln!(s, "\nparameters:");
    for p in &model.params {
        let size = p.size.map(|k| format!("[{}]", model.params[k as usize].name)).unwrap_or_default();
        let range = p.range.map(|r| format!(" in {r}")).unwrap_or_default();
        let _ = writeln!(s, "  {}{}: {} = {:?}{range}  {}", p.name, size, p.unit, p.default, p.doc);
        if !p.derived.is_empty() {
            let _ = writeln!(
                s,
                "      structural: computed from it when compiled: {} (change it in a variant)",
                p.derived.join(", ")
            );
        }
    }
    let _ = writeln!(s, "\ninputs:");
    for i in &model.inputs {
        let _ = writeln!(s, "  {}: {} = {:?}  {}", i.name, i.unit, i.default, i.doc);
    }
    let _ = writeln!(s, "\nstates:");
    for st in &model.states {
        let size = st.size.map(|k| format!("[{}]", model.params[k as usize].name)).unwrap_or_default();
        let kind = match st.kind {
            StateKind::Plain => "",
            StateKind::Coord => " (generalized coordinate)",
            StateKind::Speed => " (generalized speed)",
        };
        let _ = writeln!(s, "  {}{}: {}{}  {}", st.name, size, st.unit, kind, st.doc);
    }
    if !model.discretes.is_empty() {
        let _ = writeln!(s, "\ndiscretes:");
        for d in &model.discretes {
            let hidden = if d.hidden { "(hidden) " } else { "" };
            let _ = writeln!(s, "  {}: {} = {:?}  {}{}", d.name, d.unit, d.init, hidden, d.doc);
        }
    }
    if !model.derivation.is_empty() {
        let _ = writeln!(s, "\nLagrange's equations, M * der(speeds) = f:");
        for d in &model.derivation {
            let _ = writeln!(s, "  {d}");
        }
    }
    let _ = writeln!(s, "\nequations:");
    for eq in &model.equations {
        let st = &model.states[eq.state as usize];
        if st.kind == StateKind::Speed && model.derivation.len() > 3 {
            // With more than one coordinate the solved form is long; the system above says it.
            let _ = writeln!(s, "  der({}) = (M^-1 f)[{}]", st.name, st.name);
        } else {
            let _ = writeln!(s, "  der({}) = {}", st.name, display(&model.arena, eq.rhs, &name));
        }
    }
    for lp in &model.loops {
        let size = &model.params[lp.size as usize].name;
        let _ = writeln!(s, "  for i in 1..{}{}:", size, if lp.cyclic { " cyclic" } else { "" });
        for eq in &lp.equations {
            let _ = writeln!(
                s,
                "    der({}[i]) = {}",
                model.states[eq.state as usize].name,
                display(&model.arena, eq.rhs, &name)
            );
        }
    }
    if !model.outputs.is_empty() {
        let _ = writeln!(s, "\noutputs:");
        for o in &model.outputs {
            let _ = write!(s, "  {}: {} = {}", o.name, o.unit, display(&model.arena, o.expr, &name));
            if let Some(base) = o.base {
                let _ = write!(s, "  base {}", display(&model.arena, base, &name));
            }
            let _ = writeln!(s);
        }
    }
    if !model.array_outputs.is_empty() {
        let _ = writeln!(s, "\nindexed outputs:");
        for o in &model.array_outputs {
            let size = &model.params[o.size as usize].name;
            let cyclic = if o.cyclic { " cyclic" } else { "" };
            let _ = writeln!(s, "  for i in 1..{size}{cyclic}:");
            let _ = writeln!(
                s,
                "    {}[i]: {} = {}  {}",
                o.name,
                o.unit,
                display(&model.arena, o.expr, &name),
                o.doc
            );
        }
    }
    if !model.events.is_empty() {
        let _ = writeln!(s, "\nevents (event k fires when its g crosses from below zero to zero or above):");
        for (k, e) in model.events.iter().enumerate() {
            let _ = writeln!(s, "  [{k}] {}", e.description);
            let _ = writeln!(s, "      g = {}", display(&model.arena, e.g, &name));
            if let Some(guard) = e.guard {
                let _ = writeln!(s, "      only if {}", display(&model.arena, guard, &name));
            }
            for (d, v) in &e.assigns {
                let _ = writeln!(
                    s,
                    "      {} = {}",
                    model.discretes[*d as usize].name,
                    display(&model.arena, *v, &name)
                );
            }
        }
    }
    if !model.starts.is_empty() {
        let _ = writeln!(s, "\nat the start of a run, after the discretes are reset:");
        for (d, v) in &model.starts {
            let _ =
                writeln!(s, "  {} = {}", model.discretes[*d as usize].name, display(&model.arena, *v, &name));
        }
    }
    s
}
