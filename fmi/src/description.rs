//! `modelDescription.xml` of an FMI 2.0 Model Exchange FMU, written from the model's variables.
//!
//! The text is deterministic (no date, the variables in [`Variables`] order), so the same model and
//! parameters give the same file. The Jacobian's dependencies come from the model's sparsity pattern:
//! a derivative depends on the states in its row of the pattern and, conservatively, on every input
//! (the pattern covers states only; FMI reads a listed dependency as "may depend").

use std::fmt::Write;

use afc_runtime::Model;

use crate::variables::{Causality, Initial, Role, Variability, Variables};

/// What the description says about the FMU besides the model's own variables.
#[derive(Clone, Debug)]
pub struct Info<'a> {
    /// The `guid` attribute, which `fmi2Instantiate` checks.
    pub guid: &'a str,
    /// The model identifier: the shared library's file name without its extension.
    pub identifier: &'a str,
    /// The model's one-line description.
    pub description: &'a str,
    /// `generationTool`, e.g. "afc 0.1.0".
    pub generation_tool: &'a str,
    /// The parameters set when the FMU was exported, listed in a comment.
    pub settings: &'a [(&'a str, Option<usize>, f64)],
}

/// The whole `modelDescription.xml` of `model` at its current parameters.
pub fn model_description(model: &dyn Model, info: &Info) -> String {
    let vars = Variables::of(model);
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        s,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{}\" description=\"{}\" \
         generationTool=\"{}\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"{}\">",
        escape(model.name()),
        escape(info.guid),
        escape(info.description),
        escape(info.generation_tool),
        model.n_events()
    );
    let _ = writeln!(s, "  <!-- from {} -->", escape_comment(model.source()));
    for (name, index, value) in info.settings {
        let element = index.map_or(String::new(), |i| format!("[{i}]"));
        let _ = writeln!(s, "  <!-- exported with {}{element} = {} -->", escape_comment(name), real(*value));
    }
    let _ = writeln!(
        s,
        "  <ModelExchange modelIdentifier=\"{}\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>",
        escape(info.identifier)
    );
    let mut units: Vec<&str> = vars.list.iter().map(|v| v.unit.as_str()).filter(|u| !u.is_empty()).collect();
    units.sort_unstable();
    units.dedup();
    if !units.is_empty() {
        s.push_str("  <UnitDefinitions>\n");
        for u in units {
            let _ = writeln!(s, "    <Unit name=\"{}\"/>", escape(u));
        }
        s.push_str("  </UnitDefinitions>\n");
    }
    s.push_str("  <ModelVariables>\n");
    for (vr, v) in vars.list.iter().enumerate() {
        let _ = write!(
            s,
            "    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
            escape(&v.name),
            escape(&v.description),
            causality(v.causality),
            variability(v.variability)
        );
        if let Some(initial) = v.initial {
            let _ =
                write!(s, " initial=\"{}\"", if initial == Initial::Exact { "exact" } else { "calculated" });
        }
        s.push_str(">\n      <Real");
        if !v.unit.is_empty() {
            let _ = write!(s, " unit=\"{}\"", escape(&v.unit));
        }
        if let Role::Derivative(i) = v.role {
            // ScalarVariable indices are 1-based; state i has value reference (and position) i.
            let _ = write!(s, " derivative=\"{}\"", i + 1);
        }
        if let Some(start) = v.start {
            let _ = write!(s, " start=\"{}\"", real(start));
        }
        s.push_str("/>\n    </ScalarVariable>\n");
    }
    s.push_str("  </ModelVariables>\n");
    s.push_str("  <ModelStructure>\n");
    let outputs: Vec<usize> =
        (0..vars.list.len()).filter(|&k| vars.list[k].causality == Causality::Output).collect();
    if !outputs.is_empty() {
        s.push_str("    <Outputs>\n");
        for k in &outputs {
            let _ = writeln!(s, "      <Unknown index=\"{}\"/>", k + 1);
        }
        s.push_str("    </Outputs>\n");
    }
    if vars.n_states > 0 {
        let (row_ptr, cols) = model.jacobian_pattern();
        let inputs: Vec<usize> =
            (0..vars.list.len()).filter(|&k| matches!(vars.list[k].role, Role::Input(_))).collect();
        s.push_str("    <Derivatives>\n");
        for i in 0..vars.n_states {
            let mut deps: Vec<usize> = cols[row_ptr[i]..row_ptr[i + 1]].iter().map(|j| j + 1).collect();
            deps.sort_unstable();
            deps.dedup();
            deps.extend(inputs.iter().map(|k| k + 1));
            let list: Vec<String> = deps.iter().map(usize::to_string).collect();
            let _ = writeln!(
                s,
                "      <Unknown index=\"{}\" dependencies=\"{}\"/>",
                vars.derivative_of(i) + 1,
                list.join(" ")
            );
        }
        s.push_str("    </Derivatives>\n");
    }
    // Every output, state and derivative is computed during initialization (a state's initial
    // value is an expression of the parameters); their dependencies are not given (all knowns).
    let initial: Vec<usize> = (0..vars.list.len())
        .filter(|&k| {
            let v = &vars.list[k];
            v.initial == Some(Initial::Calculated)
                && matches!(
                    v.role,
                    Role::State(_) | Role::Derivative(_) | Role::Output(_) | Role::ArrayOutput { .. }
                )
        })
        .collect();
    if !initial.is_empty() {
        s.push_str("    <InitialUnknowns>\n");
        for k in initial {
            let _ = writeln!(s, "      <Unknown index=\"{}\"/>", k + 1);
        }
        s.push_str("    </InitialUnknowns>\n");
    }
    s.push_str("  </ModelStructure>\n");
    s.push_str("</fmiModelDescription>\n");
    s
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
    }
}

fn variability(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// A real as XML Schema's `xs:double` reads it back exactly (Rust's shortest round-trip form).
fn real(v: f64) -> String {
    if v.is_nan() {
        "NaN".to_string()
    } else if v.is_infinite() {
        if v > 0.0 { "INF" } else { "-INF" }.to_string()
    } else {
        format!("{v:?}")
    }
}

/// Text as an XML attribute value.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' | '\r' | '\t' => out.push(' '),
            c if (c as u32) < 0x20 => {}
            c => out.push(c),
        }
    }
    out
}

/// Text inside an XML comment, which may not contain `--`.
fn escape_comment(text: &str) -> String {
    escape(text).replace("--", "- -")
}
