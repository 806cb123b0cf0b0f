//! `afc model ...`: checking, showing, emitting and evaluating model files at run time.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use codegen::interp::{Interpreted, ParamValues};
use codegen::jit::Jitted;

use super::CliError;
use crate::system::{parse_assignment, Assignment, SystemError};

type CmdResult = Result<ExitCode, CliError>;

pub fn check(files: &[PathBuf]) -> CmdResult {
    let mut ok = true;
    for f in files {
        match codegen::compile_file_in(f, &crate::system::model_search_path()) {
            Ok(_) => println!("{}: ok", f.display()),
            Err(d) => {
                eprint!("{d}");
                ok = false;
            }
        }
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

pub fn show(file: &Path) -> CmdResult {
    let c = codegen::compile_file_in(file, &crate::system::model_search_path()).map_err(CliError::Codegen)?;
    print!("{}", codegen::show::show(&c.model));
    Ok(ExitCode::SUCCESS)
}

pub fn emit(file: &Path) -> CmdResult {
    let c = codegen::compile_file_in(file, &crate::system::model_search_path()).map_err(CliError::Codegen)?;
    print!("{}", codegen::emit(&c).map_err(CliError::Codegen)?);
    Ok(ExitCode::SUCCESS)
}

/// Parses a `--set NAME=VALUE` or `--set NAME[K]=VALUE` of `afc model eval` with the parser of
/// every command, in this command's words where they differ.
pub fn parse_set(text: &str) -> Result<Assignment, CliError> {
    let a = parse_assignment(text, "`k=2.6e9` or `x[3]=0.1`").map_err(|e| match e {
        SystemError::Key { text, source } => match *source {
            SystemError::BadIndex { name, .. } => CliError::Index { text, name },
            source => SystemError::Key { text, source: Box::new(source) }.into(),
        },
        e => e.into(),
    })?;
    if a.name.is_empty() {
        return Err(
            SystemError::Key { text: text.to_string(), source: Box::new(SystemError::EmptyName) }.into()
        );
    }
    Ok(a)
}

/// A model loaded at run time with a point to evaluate at.
pub struct Point {
    pub model: Interpreted,
    /// The JIT's compilation of `model` unless `--engine interp` chose the interpreter (or the
    /// JIT could not compile it).
    pub jit: Option<Jitted>,
    pub params: ParamValues,
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    pub state_names: Vec<String>,
}

/// Loads a model file and builds the evaluation point: parameters first (sizes decide the layout),
/// then the initial state, then state and input overrides.
pub fn point(file: &Path, sets: &[String]) -> Result<Point, CliError> {
    let c = codegen::compile_file_in(file, &crate::system::model_search_path()).map_err(CliError::Codegen)?;
    let model = Interpreted::new(c.model).map_err(CliError::Codegen)?;
    let assignments: Vec<Assignment> = sets.iter().map(|s| parse_set(s)).collect::<Result<_, _>>()?;
    let mut params = model.default_params();
    // Discrete variables are set like parameters: their values live with the parameters.
    let is_param = |n: &str| {
        model.model.params.iter().any(|p| p.name == n) || model.model.discretes.iter().any(|d| d.name == n)
    };
    // Sizes before arrays, so that an element of a resized array can be set.
    for a in assignments.iter().filter(|a| is_param(&a.name)) {
        let is_size = model.model.params.iter().any(|p| p.name == a.name && p.is_size);
        if is_size {
            model
                .set_param(&mut params, &a.name, a.index, a.value)
                .map_err(|message| CliError::SetRejected { name: a.name.clone(), message })?;
        }
    }
    for a in assignments.iter().filter(|a| is_param(&a.name)) {
        model
            .set_param(&mut params, &a.name, a.index, a.value)
            .map_err(|message| CliError::SetRejected { name: a.name.clone(), message })?;
    }
    model.validate(&params).map_err(CliError::Codegen)?;
    let (offsets, n) = model.layout(&params);
    let mut x = vec![0.0; n];
    model.initial_state(&params, &mut x);
    let mut u: Vec<f64> = model.model.inputs.iter().map(|i| i.default).collect();
    let mut state_names = Vec::with_capacity(n);
    for s in &model.model.states {
        match s.size {
            None => state_names.push(s.name.clone()),
            Some(p) => {
                for k in 1..=model.model.size_of(&params.scalars, p) {
                    state_names.push(format!("{}[{k}]", s.name));
                }
            }
        }
    }
    for a in assignments.iter().filter(|a| !is_param(&a.name)) {
        if let Some(k) = model.model.inputs.iter().position(|i| i.name == a.name) {
            if a.index.is_some() {
                return Err(CliError::InputNotArray(a.name.clone()));
            }
            u[k] = a.value;
        } else if let Some(s) = model.model.states.iter().position(|s| s.name == a.name) {
            let info = &model.model.states[s];
            let slot = match (info.size, a.index) {
                (None, None) => offsets[s],
                (Some(p), Some(k)) => {
                    let len = model.model.size_of(&params.scalars, p);
                    if k < 1 || k > len {
                        return Err(CliError::IndexOutside { name: a.name.clone(), index: k, len });
                    }
                    offsets[s] + k - 1
                }
                (Some(_), None) => return Err(CliError::StateIsArray(a.name.clone())),
                (None, Some(_)) => return Err(CliError::StateNotArray(a.name.clone())),
            };
            x[slot] = a.value;
        } else {
            return Err(CliError::UnknownName { name: a.name.clone(), model: model.model.name.clone() });
        }
    }
    let jit = crate::system::engine::compile(&model, crate::system::engine::engine(), file);
    Ok(Point { model, jit, params, x, u, state_names })
}

pub fn eval(file: &Path, sets: &[String], json: bool, t: f64) -> CmdResult {
    let p = point(file, sets)?;
    let n = p.x.len();
    let mut dx = vec![0.0; n];
    let (row_ptr, col_idx) = p.model.jacobian_pattern(&p.params);
    let mut values = vec![0.0; col_idx.len()];
    let mut y = vec![0.0; p.model.model.outputs.len()];
    match &p.jit {
        Some(j) => {
            j.rhs(t, &p.x, &p.u, &p.params, &mut dx);
            j.jacobian(t, &p.x, &p.u, &p.params, &mut values);
            j.outputs(t, &p.x, &p.u, &p.params, &mut y);
        }
        None => {
            p.model.rhs(t, &p.x, &p.u, &p.params, &mut dx);
            p.model.jacobian(t, &p.x, &p.u, &p.params, &mut values);
            p.model.outputs(t, &p.x, &p.u, &p.params, &mut y);
        }
    }
    let mut rows = Vec::with_capacity(col_idx.len());
    for r in 0..n {
        for _ in row_ptr[r]..row_ptr[r + 1] {
            rows.push(r);
        }
    }
    if json {
        // JSON has no NaN or infinity: they are written as the strings "NaN", "inf" and "-inf"
        // rather than as null, which would hide which one it was.
        let number =
            |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::json!(format!("{v}")) };
        let numbers = |vs: &[f64]| vs.iter().map(|&v| number(v)).collect::<Vec<_>>();
        let mut outputs = serde_json::Map::new();
        for (o, v) in p.model.model.outputs.iter().zip(&y) {
            outputs.insert(o.name.clone(), number(*v));
        }
        let obj = serde_json::json!({
            "states": p.state_names,
            "rhs": numbers(&dx),
            "jacobian": { "rows": rows, "cols": col_idx, "values": numbers(&values) },
            "outputs": outputs,
        });
        println!("{obj}");
    } else {
        println!("{:<24} {:>24} {:>24}", "state", "value", "der");
        for ((name, x), d) in p.state_names.iter().zip(&p.x).zip(&dx) {
            println!("{name:<24} {x:>24.16e} {d:>24.16e}");
        }
        println!("\njacobian ({} nonzeros):", values.len());
        for ((r, c), v) in rows.iter().zip(&col_idx).zip(&values) {
            println!("  d der({}) / d {} = {v:.16e}", p.state_names[*r], p.state_names[*c]);
        }
        if !y.is_empty() {
            println!("\noutputs:");
            for (o, v) in p.model.model.outputs.iter().zip(&y) {
                println!("  {:<22} {v:>24.16e} {}", o.name, o.unit);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
