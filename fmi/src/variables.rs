//! The FMU's scalar variables: every state, derivative, input, output, parameter and discrete
//! variable of a model, one element at a time, in one order.
//!
//! The value reference of a variable is its position in [`Variables::list`]; the FMU's C functions
//! (`fmi2GetReal`, `fmi2SetReal`) and `modelDescription.xml` both take the numbering from here, so
//! the two cannot disagree. The order is: states, their derivatives (in the states' order), inputs,
//! outputs, the elements of indexed outputs, parameters (array parameters element by element),
//! the size parameters, then the discrete variables.

use afc_runtime::Model;

/// FMI's `causality`: how the variable is seen from outside the FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
}

/// FMI's `variability`: when the variable's value may change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// Never: the size parameters, which fix the state vector's length when the FMU is exported.
    Constant,
    /// Only before initialization: the parameters (a new value also changes the initial state).
    Fixed,
    /// Only at events: the discrete variables of `when` blocks.
    Discrete,
    Continuous,
}

/// FMI's `initial`: whether the start value is the initial value or computed during initialization.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Calculated,
}

/// What a variable is in the model, with the index that the model's functions use for it.
#[derive(Clone, Debug, PartialEq)]
pub enum Role {
    /// `x[i]`.
    State(usize),
    /// `dx[i]`, the right-hand side.
    Derivative(usize),
    /// `u[j]`.
    Input(usize),
    /// `y[k]` of `eval_outputs`.
    Output(usize),
    /// Element `i` (0-based) of indexed output `k`.
    ArrayOutput { k: usize, i: usize },
    /// A parameter the environment may set before initialization; `index` is 1-based for an
    /// element of an array parameter.
    Param { name: &'static str, index: Option<usize> },
    /// A parameter that gives an array's length: constant in the FMU.
    Size { name: &'static str },
    /// Position `j` in the model's `discretes()`.
    Discrete(usize),
}

/// One scalar variable of the FMU.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// The structured name: `chain.x[3]`, `der(chain.x[3])`, `drive.gb.J_2`.
    pub name: String,
    pub role: Role,
    pub unit: String,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` for inputs, which have a start value but no `initial` attribute.
    pub initial: Option<Initial>,
    pub start: Option<f64>,
}

/// Every scalar variable of a model at its current parameter values.
#[derive(Clone, Debug)]
pub struct Variables {
    pub list: Vec<Variable>,
    pub n_states: usize,
}

impl Variables {
    /// The variables of `model` with its current parameters: array lengths and start values are
    /// the ones the model has now.
    pub fn of(model: &dyn Model) -> Variables {
        let mut list = Vec::new();
        let n_states = model.n_states();
        let states = state_elements(model);
        for (i, (name, unit, doc)) in states.iter().enumerate() {
            list.push(Variable {
                name: name.clone(),
                role: Role::State(i),
                unit: unit.clone(),
                description: doc.clone(),
                causality: Causality::Local,
                variability: Variability::Continuous,
                initial: Some(Initial::Calculated),
                start: None,
            });
        }
        for (i, (name, unit, doc)) in states.iter().enumerate() {
            list.push(Variable {
                name: format!("der({name})"),
                role: Role::Derivative(i),
                unit: per_second(unit),
                description: format!("time derivative of {name}: {doc}"),
                causality: Causality::Local,
                variability: Variability::Continuous,
                initial: Some(Initial::Calculated),
                start: None,
            });
        }
        for (j, input) in model.inputs().iter().enumerate() {
            list.push(Variable {
                name: input.name.to_string(),
                role: Role::Input(j),
                unit: input.unit.to_string(),
                description: input.doc.to_string(),
                causality: Causality::Input,
                variability: Variability::Continuous,
                initial: None,
                start: Some(input.default),
            });
        }
        for (k, output) in model.outputs().iter().enumerate() {
            list.push(Variable {
                name: output.name.to_string(),
                role: Role::Output(k),
                unit: output.unit.to_string(),
                description: output.doc.to_string(),
                causality: Causality::Output,
                variability: Variability::Continuous,
                initial: Some(Initial::Calculated),
                start: None,
            });
        }
        for (k, output) in model.array_outputs().iter().enumerate() {
            for i in 0..model.array_output_len(k) {
                list.push(Variable {
                    name: format!("{}[{}]", output.name, i + 1),
                    role: Role::ArrayOutput { k, i },
                    unit: output.unit.to_string(),
                    description: output.doc.to_string(),
                    causality: Causality::Output,
                    variability: Variability::Continuous,
                    initial: Some(Initial::Calculated),
                    start: None,
                });
            }
        }
        let sizes = size_parameters(model);
        for param in model.params().iter().filter(|p| !sizes.contains(&p.name)) {
            let elements: Vec<Option<usize>> = match param.size {
                None => vec![None],
                Some(size) => (1..=length(model, size)).map(Some).collect(),
            };
            for index in elements {
                let name = match index {
                    None => param.name.to_string(),
                    Some(i) => format!("{}[{i}]", param.name),
                };
                list.push(Variable {
                    name,
                    role: Role::Param { name: param.name, index },
                    unit: param.unit.to_string(),
                    description: param.doc.to_string(),
                    causality: Causality::Parameter,
                    variability: Variability::Fixed,
                    initial: Some(Initial::Exact),
                    start: Some(model.get(param.name, index).unwrap_or(param.default)),
                });
            }
        }
        for param in model.params().iter().filter(|p| sizes.contains(&p.name)) {
            list.push(Variable {
                name: param.name.to_string(),
                role: Role::Size { name: param.name },
                unit: param.unit.to_string(),
                description: format!("{} (an array length, fixed when the FMU was exported)", param.doc),
                causality: Causality::Local,
                variability: Variability::Constant,
                initial: Some(Initial::Exact),
                start: Some(model.get(param.name, None).unwrap_or(param.default)),
            });
        }
        for (j, d) in model.discretes().iter().enumerate() {
            // The timers of `held(COND, DURATION)` are the compiler's, not the model file's.
            if d.hidden {
                continue;
            }
            list.push(Variable {
                name: d.name.to_string(),
                role: Role::Discrete(j),
                unit: d.unit.to_string(),
                description: d.doc.to_string(),
                causality: Causality::Local,
                variability: Variability::Discrete,
                initial: Some(Initial::Calculated),
                start: None,
            });
        }
        Variables { list, n_states }
    }

    /// The value reference of the derivative of state `i`, and of state `i` itself, are
    /// `n_states + i` and `i`.
    pub fn derivative_of(&self, i: usize) -> usize {
        self.n_states + i
    }
}

/// Each element of the state vector: its structured name, unit and description.
fn state_elements(model: &dyn Model) -> Vec<(String, String, String)> {
    let (offsets, n) = model.layout();
    let mut out = vec![(String::new(), String::new(), String::new()); n];
    for (s, meta) in model.states().iter().enumerate() {
        let base = offsets.get(s).copied().unwrap_or(0);
        match meta.size {
            None if base < n => {
                out[base] = (meta.name.to_string(), meta.unit.to_string(), meta.doc.to_string())
            }
            None => {}
            Some(size) => {
                for k in 0..length(model, size) {
                    if base + k < n {
                        out[base + k] = (
                            format!("{}[{}]", meta.name, k + 1),
                            meta.unit.to_string(),
                            meta.doc.to_string(),
                        );
                    }
                }
            }
        }
    }
    out
}

/// The parameters that give the length of an array state, parameter or indexed output.
fn size_parameters(model: &dyn Model) -> Vec<&'static str> {
    let mut sizes: Vec<&'static str> = model.states().iter().filter_map(|s| s.size).collect();
    sizes.extend(model.params().iter().filter_map(|p| p.size));
    sizes.extend(model.array_outputs().iter().map(|o| o.size));
    sizes.sort_unstable();
    sizes.dedup();
    sizes
}

fn length(model: &dyn Model, size: &str) -> usize {
    model.get(size, None).unwrap_or(0.0).max(0.0) as usize
}

/// The unit of a quantity's time derivative, spelled as the model files spell units.
pub fn per_second(unit: &str) -> String {
    match unit {
        "1" | "" => "1/s".to_string(),
        u if u.ends_with("/s") => format!("{u}^2"),
        u => format!("{u}/s"),
    }
}
