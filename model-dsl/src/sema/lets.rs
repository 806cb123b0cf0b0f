//! Lets and outputs, checked in the order of their dependencies so that a let without a written
//! unit has its unit inferred before anything uses it; cyclic definitions are reported here.

use super::indices::IndexForm;
use super::*;

/// A let or output in the dependency graph of definitions.
pub(super) struct DefNode<'a> {
    name: String,
    kind: Kind,
    name_span: Span,
    value: &'a Expr,
    lp: Option<&'a ForBlock>,
    /// Whether it is an indexed let, `let T[i] = ..`.
    indexed: bool,
    /// Whether this is the declaration the name resolves to (not a duplicate).
    primary: bool,
    /// The unit written for it, if any.
    declared: Option<&'a UnitExpr>,
}

impl<'a> Checker<'a> {
    /// Checks lets and outputs in dependency order, reporting cyclic definitions, and infers the
    /// units of lets written without one.
    pub(super) fn check_definitions(&mut self) {
        let model = self.model;
        let mut nodes: Vec<DefNode<'a>> = Vec::new();
        collect_defs(&model.items, None, &mut nodes);
        for node in &mut nodes {
            node.primary = self.syms.get(&node.name).is_some_and(|s| s.span == node.name_span);
        }
        let index: HashMap<&str, usize> =
            nodes.iter().enumerate().filter(|(_, n)| n.primary).map(|(i, n)| (n.name.as_str(), i)).collect();

        // The definitions each node uses; a node's use of itself is reported here and dropped.
        let mut deps: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            let mut refs = Vec::new();
            collect_refs(node.value, node.lp, &mut refs);
            for (name, idx, span) in refs {
                let Some(&j) = index.get(name.as_str()) else { continue };
                if j != i {
                    deps[i].insert(j);
                    continue;
                }
                let cx = Cx::any(node.lp);
                match (node.indexed, idx.map(|e| self.classify_index(e, cx))) {
                    (true, Some(IndexForm::Loop(0))) | (false, _) => {
                        let shown =
                            if node.indexed { format!("{}[i]", node.name) } else { node.name.clone() };
                        self.error(
                            span,
                            format!("cyclic definition: `{shown}` is defined in terms of itself"),
                            format!("`{shown}` is used in its own definition"),
                        );
                    }
                    (true, _) => {
                        let var = node.lp.map_or("i", |f| f.var.name.as_str());
                        self.error(
                            span,
                            format!(
                                "`{}[{var}]` is defined from `{}`: a let cannot be a recurrence",
                                node.name,
                                self.snippet(span)
                            ),
                            format!("expected no other element of `{}`", node.name),
                        );
                        self.note(
                            "the elements of a let are all defined at once, not one after another; \
                             write the recurrence as a state, or spell out the terms",
                        );
                    }
                }
            }
        }

        // Kahn's algorithm: a node is ready when everything it uses is.
        let mut remaining: Vec<usize> = deps.iter().map(BTreeSet::len).collect();
        let mut users: Vec<Vec<usize>> = vec![Vec::new(); nodes.len()];
        for (i, d) in deps.iter().enumerate() {
            for &j in d {
                users[j].push(i);
            }
        }
        let mut ready: BTreeSet<usize> = (0..nodes.len()).filter(|&i| remaining[i] == 0).collect();
        let mut order = Vec::with_capacity(nodes.len());
        let mut placed = vec![false; nodes.len()];
        while let Some(i) = ready.pop_first() {
            order.push(i);
            placed[i] = true;
            for &u in &users[i] {
                remaining[u] -= 1;
                if remaining[u] == 0 {
                    ready.insert(u);
                }
            }
        }
        let left: Vec<usize> = (0..nodes.len()).filter(|&i| !placed[i]).collect();
        self.report_cycles(&nodes, &deps, &left);

        for i in order.into_iter().chain(left) {
            self.check_definition(&nodes[i]);
        }
    }

    /// Reports one cycle through each group of mutually dependent definitions among `left`.
    pub(super) fn report_cycles(&mut self, nodes: &[DefNode<'a>], deps: &[BTreeSet<usize>], left: &[usize]) {
        let in_left: BTreeSet<usize> = left.iter().copied().collect();
        let mut reported = vec![false; nodes.len()];
        for &start in left {
            if reported[start] {
                continue;
            }
            // The shortest way from `start` back to itself, by breadth-first search.
            let mut parent: HashMap<usize, usize> = HashMap::new();
            let mut queue = VecDeque::from([start]);
            let mut closing = None;
            while let Some(cur) = queue.pop_front() {
                for &next in &deps[cur] {
                    if !in_left.contains(&next) {
                        continue;
                    }
                    if next == start {
                        closing = Some(cur);
                        break;
                    }
                    if let std::collections::hash_map::Entry::Vacant(e) = parent.entry(next) {
                        e.insert(cur);
                        queue.push_back(next);
                    }
                }
                if closing.is_some() {
                    break;
                }
            }
            let Some(mut cur) = closing else { continue };
            let mut cycle = vec![cur];
            while cur != start {
                match parent.get(&cur) {
                    Some(&p) => {
                        cur = p;
                        cycle.push(cur);
                    }
                    None => break,
                }
            }
            cycle.reverse();
            if cycle.iter().any(|&i| reported[i]) {
                continue;
            }
            for &i in &cycle {
                reported[i] = true;
            }
            let mut chain: Vec<String> = cycle.iter().map(|&i| format!("`{}`", nodes[i].name)).collect();
            chain.push(format!("`{}`", nodes[start].name));
            let first = &nodes[start];
            let through = nodes[cycle.get(1).copied().unwrap_or(start)].name.clone();
            self.error(
                first.name_span,
                format!("cyclic definition: {}", chain.join(" -> ")),
                format!("`{}` depends on itself through `{through}`", first.name),
            );
            let uses: Vec<String> = cycle
                .iter()
                .enumerate()
                .map(|(k, &i)| {
                    let next = cycle.get(k + 1).copied().unwrap_or(start);
                    format!(
                        "`{}` uses `{}` (line {})",
                        nodes[i].name,
                        nodes[next].name,
                        self.line(nodes[i].name_span)
                    )
                })
                .collect();
            self.note(uses.join(", "));
            self.note("a let or output cannot use its own value, directly or through other definitions");
        }
    }

    /// Checks one let or output, and records the inferred unit of a let written without one.
    pub(super) fn check_definition(&mut self, node: &DefNode<'a>) {
        let cx = Cx::any(node.lp);
        let v = self.eval(node.value, cx);
        if !node.primary {
            return;
        }
        if node.declared.is_some() {
            let name = Ident { name: node.name.clone(), span: node.name_span };
            self.expect_declared(&name, node.value, v, "value");
        } else if v.boolean {
            self.error(
                node.value.span,
                "a condition is not a number",
                "expected a number, found a comparison",
            );
        } else if let Some(sym) = self.syms.get_mut(&node.name) {
            sym.unit = v.dim.map(Unit::of);
        }
        if node.kind == Kind::Let {
            self.check_let_target(node);
        }
        if node.kind == Kind::Output {
            self.check_output_target(node);
        }
    }

    /// Checks how an output is indexed: `output NAME[i]` by the loop variable inside a `for` block,
    /// a plain `output NAME` outside loops.
    pub(super) fn check_output_target(&mut self, node: &DefNode<'a>) {
        let model = self.model;
        let Some(index) = find_output_index(&model.items, node.name_span) else { return };
        match (node.lp, index) {
            (None, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{}` is an indexed output outside a `for` block", node.name),
                    "expected no index here",
                );
                self.note(format!(
                    "an indexed output, `output {}[i]: UNIT = ...`, is defined inside `for i in 1..n {{ ... }}`, one value per element",
                    node.name
                ));
            }
            (Some(f), None) => {
                let var = &f.var.name;
                self.error(
                    node.name_span,
                    format!("an output inside a `for` block must be indexed by the loop variable `{var}`"),
                    format!("expected `{}[{var}]`", node.name),
                );
                self.note("a scalar output is declared outside loops; use a `sum` there to reduce an array");
            }
            (Some(f), Some(idx)) => self.check_loop_element(f, idx, "an output", &node.name),
            (None, None) => {}
        }
    }

    /// Inside `for i in ...`, an indexed let or output (`what`) named `name` must define element `i`:
    /// its index is the loop variable itself.
    pub(super) fn check_loop_element(&mut self, f: &ForBlock, idx: &Expr, what: &str, name: &str) {
        let is_var =
            matches!(&idx.kind, ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == f.var.name);
        if !is_var {
            let var = &f.var.name;
            self.error(
                idx.span,
                format!("{what} inside a `for` block defines element `{var}`"),
                format!("expected `{name}[{var}]`"),
            );
        }
    }

    /// Checks how a let is indexed: by the loop variable inside a `for` block, not at all outside.
    pub(super) fn check_let_target(&mut self, node: &DefNode<'a>) {
        let model = self.model;
        let Some(target) = find_let_target(&model.items, node.name_span) else { return };
        match (node.lp, &target.index) {
            (None, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{}` is indexed outside a `for` block", node.name),
                    "expected no index here",
                );
                self.note("an indexed let, `let x[i] = ...`, is defined inside `for i in 1..n { ... }`");
            }
            (Some(f), None) => {
                let var = &f.var.name;
                self.error(
                    node.name_span,
                    format!("a let inside a `for` block must be indexed by the loop variable `{var}`"),
                    format!("expected `{}[{var}]`", node.name),
                );
            }
            (Some(f), Some(idx)) => self.check_loop_element(f, idx, "a let", &node.name),
            (None, None) => {}
        }
    }
}

/// Collects the lets and outputs of `items` in source order.
pub(super) fn collect_defs<'a>(items: &'a [Item], lp: Option<&'a ForBlock>, out: &mut Vec<DefNode<'a>>) {
    for item in items {
        match item {
            Item::Let { target, unit, value, .. } => {
                if let Some(name) = target.name.parts.first() {
                    out.push(DefNode {
                        name: name.name.clone(),
                        kind: Kind::Let,
                        name_span: name.span,
                        value,
                        lp,
                        indexed: target.index.is_some() && lp.is_some(),
                        primary: false,
                        declared: unit.as_ref(),
                    });
                }
            }
            Item::Output { decl, index, value, .. } => out.push(DefNode {
                name: decl.name.name.clone(),
                kind: Kind::Output,
                name_span: decl.name.span,
                value,
                lp,
                indexed: index.is_some() && lp.is_some(),
                primary: false,
                declared: decl.unit.as_ref(),
            }),
            Item::For(f) => collect_defs(&f.items, Some(f), out),
            _ => {}
        }
    }
}

/// The target of the let whose name is at `span`.
pub(super) fn find_let_target(items: &[Item], span: Span) -> Option<&Target> {
    items.iter().find_map(|item| match item {
        Item::Let { target, .. } if target.name.parts.first().is_some_and(|p| p.span == span) => Some(target),
        Item::For(f) => find_let_target(&f.items, span),
        _ => None,
    })
}

/// The written index of the output whose name is at `span`: `Some(None)` for a plain output.
pub(super) fn find_output_index(items: &[Item], span: Span) -> Option<Option<&Expr>> {
    items.iter().find_map(|item| match item {
        Item::Output { decl, index, .. } if decl.name.span == span => Some(index.as_ref()),
        Item::For(f) => find_output_index(&f.items, span),
        _ => None,
    })
}

/// Collects the plain names an expression uses (not the loop variable), with their index and span.
pub(super) fn collect_refs<'e>(
    e: &'e Expr,
    lp: Option<&ForBlock>,
    out: &mut Vec<(String, Option<&'e Expr>, Span)>,
) {
    let var = lp.map(|f| f.var.name.as_str());
    match &e.kind {
        ExprKind::Number(_) => {}
        ExprKind::Name(p) => {
            if let [id] = p.parts.as_slice() {
                if Some(id.name.as_str()) != var {
                    out.push((id.name.clone(), None, e.span));
                }
            }
        }
        ExprKind::Index(p, idx) => {
            if let [id] = p.parts.as_slice() {
                out.push((id.name.clone(), Some(idx), e.span));
            }
            collect_refs(idx, lp, out);
        }
        ExprKind::Call(_, args) => {
            for a in args {
                collect_refs(a, lp, out);
            }
        }
        ExprKind::Unary(_, a) => collect_refs(a, lp, out),
        ExprKind::Binary(_, a, b) => {
            collect_refs(a, lp, out);
            collect_refs(b, lp, out);
        }
        ExprKind::If(c, a, b) => {
            collect_refs(c, lp, out);
            collect_refs(a, lp, out);
            collect_refs(b, lp, out);
        }
        ExprKind::Sum(sum) => {
            collect_refs(&sum.range.hi, lp, out);
            collect_refs(&sum.body, Some(&sum.range), out);
        }
    }
}
