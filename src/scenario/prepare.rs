//! A scenario checked against its system and ready to run ([`Prepared`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::arrays::{apply_groups, check_arrays};
use super::checks::{check_metrics, check_profiles, check_psds, PsdSpec};
use super::file::{MethodName, Overrides, ScenarioFile, Source};
use super::inputs::{schedule_of, value_text};
use super::ScenarioError;
use crate::analysis::metrics::MetricSpec;
use crate::output::arrays::ArraySpec;
use crate::output::format::list_names;
use crate::output::record::{ProfileSpec, Signal, SignalSource};
use crate::solve::{
    Adaptive, Inputs, Method, Schedule, Settings, DEFAULT_EVENT_TOL, DEFAULT_MAX_STEPS, DEFAULT_RK4_STEP,
    DEFAULT_VERLET_STEP,
};
use crate::system::{self, parse_assignment, parse_key, System};

/// The largest number of recorded samples a run may ask for.
pub const MAX_SAMPLES: f64 = 1e7;

/// A plot panel with its signals as indices into [`Prepared::signals`].
#[derive(Clone, Debug, PartialEq)]
pub struct PlotSpec {
    pub title: String,
    pub signals: Vec<usize>,
    pub per_unit: bool,
    /// The time window of the panel's own plot.
    pub window: Option<(f64, f64)>,
}

/// A checked scenario with its system, ready to run.
pub struct Prepared {
    pub name: String,
    pub description: String,
    /// The system as written in the scenario.
    pub system_spec: String,
    /// The model file of a system loaded at run time.
    pub system_path: Option<PathBuf>,
    pub system: Box<dyn System>,
    pub inputs: Inputs,
    pub x0: Vec<f64>,
    pub settings: Settings,
    pub signals: Vec<Signal>,
    pub plots: Vec<PlotSpec>,
    pub profiles: Vec<ProfileSpec>,
    pub psds: Vec<PsdSpec>,
    pub metrics: Vec<MetricSpec>,
    /// The `[[array]]` recordings.
    pub arrays: Vec<ArraySpec>,
    /// Per `[[group]]`, the parameter and the 1-based elements it was set on.
    pub groups: Vec<(String, Vec<usize>)>,
    /// The scenario with the overrides merged in.
    pub effective: ScenarioFile,
    pub source: Source,
    pub overrides: Overrides,
}

impl Prepared {
    /// A run of `system` from its initial state without a scenario file: every output recorded,
    /// one plot panel per output. For tests and for programs that build systems themselves.
    pub fn new(name: &str, system: Box<dyn System>, inputs: Inputs, settings: Settings) -> Prepared {
        let mut x0 = vec![0.0; system.n_states()];
        system.initial_state(&mut x0);
        let units = system.output_units();
        let signals: Vec<Signal> = system
            .output_names()
            .into_iter()
            .enumerate()
            .map(|(k, n)| Signal {
                name: n,
                unit: units.get(k).cloned().unwrap_or_default(),
                source: SignalSource::Output(k),
                base: None,
            })
            .collect();
        let plots = signals
            .iter()
            .enumerate()
            .map(|(k, s)| PlotSpec { title: s.name.clone(), signals: vec![k], per_unit: false, window: None })
            .collect();
        let effective = ScenarioFile {
            name: Some(name.to_string()),
            system: system.name().to_string(),
            t_end: settings.t_end,
            ..Default::default()
        };
        Prepared {
            name: name.to_string(),
            description: String::new(),
            system_spec: system.name().to_string(),
            system_path: None,
            system,
            inputs,
            x0,
            settings,
            signals,
            plots,
            profiles: Vec::new(),
            psds: Vec::new(),
            metrics: Vec::new(),
            arrays: Vec::new(),
            groups: Vec::new(),
            effective,
            source: Source {
                origin: name.to_string(),
                base_dir: PathBuf::from("."),
                stem: name.to_string(),
                text: String::new(),
            },
            overrides: Overrides::default(),
        }
    }
}

fn positive(origin: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ScenarioError::Invalid(format!("{origin}: {key} = {v}: must be a positive number of seconds")))
    }
}

/// Where a `--set NAME=VALUE` goes.
enum SetTarget {
    Param,
    Input,
    State,
}

/// Merges the overrides into the scenario, deciding for each `--set` whether it names a parameter,
/// an input or a state of `sys`. Returns the parameter keys that came from `--set`, with the
/// argument as given, so that a later error can name the argument rather than the file.
fn merge_overrides(
    file: &mut ScenarioFile,
    ov: &Overrides,
    sys: &dyn System,
) -> Result<BTreeMap<String, String>, ScenarioError> {
    let mut from_cli = BTreeMap::new();
    if let Some(t) = ov.t_end {
        file.t_end = t;
    }
    if let Some(m) = &ov.method {
        let method = MethodName::parse(m)
            .map_err(|e| ScenarioError::At { at: format!("--method {m}"), source: Box::new(e) })?;
        // A fixed step belongs to the file's method: `--method rk4` on a Verlet scenario takes
        // RK4's default step (the thesis' 1e-5 s), not Verlet's; likewise the tolerances of an
        // adaptive scenario do not follow it to a fixed-step method.
        if file.integrator.method.unwrap_or_default() != method {
            file.integrator.step = None;
            if method.is_fixed_step() {
                let ig = &mut file.integrator;
                (ig.rtol, ig.atol, ig.max_step, ig.initial_step) = (None, None, None, None);
                ig.nominal.clear();
            }
        }
        file.integrator.method = Some(method);
    }
    // `integrator_settings` checks the file's step the same way; these name the flag instead.
    if let Some(h) = ov.step {
        let method = file.integrator.method.unwrap_or_default();
        if !method.is_fixed_step() {
            return Err(ScenarioError::StepNotTaken { step: h, method: method.name() });
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(ScenarioError::BadStep(h));
        }
        file.integrator.step = Some(h);
    }
    let params: Vec<String> = sys.params().into_iter().map(|p| p.name).collect();
    let inputs = sys.input_names();
    let states = sys.state_names();
    let state_bases: Vec<&str> = states.iter().map(|s| s.split('[').next().unwrap_or(s)).collect();
    let mut seen: BTreeMap<String, &String> = BTreeMap::new();
    let mut scales: Vec<Scale> = Vec::new();
    for text in &ov.sets {
        if let Some(scale) = parse_scale(text, &params)? {
            if let Some(earlier) = scales.iter().find(|s| s.key == scale.key) {
                return Err(ScenarioError::Invalid(format!(
                    "--set `{text}`: `{}` is already scaled by --set `{}`; scale it once",
                    scale.key, earlier.text
                )));
            }
            scales.push(scale);
            continue;
        }
        let a = parse_assignment(text, "`J=40` or `x[3]=0.1`")?;
        if let Some(earlier) = seen.insert(a.key.clone(), text) {
            return Err(ScenarioError::Invalid(format!(
                "--set `{text}`: `{}` is already set by --set `{earlier}`; give each once",
                a.key
            )));
        }
        let name = a.name;
        let target = if params.contains(&name) {
            SetTarget::Param
        } else if inputs.contains(&name) {
            SetTarget::Input
        } else if state_bases.contains(&name.as_str()) {
            SetTarget::State
        } else if params.is_empty() {
            // The system does not list its parameters: let set_param decide.
            SetTarget::Param
        } else {
            return Err(ScenarioError::Invalid(format!(
                "--set `{text}`: `{}` has no parameter, input or state named `{name}`; its parameters are: {}; its inputs are: {}",
                sys.name(),
                list_names(&params),
                list_names(&inputs)
            )));
        };
        let key = a.key;
        match target {
            SetTarget::Param => {
                from_cli.insert(key.clone(), text.clone());
                file.params.insert(key, a.value);
            }
            SetTarget::Input => {
                if key != name {
                    return Err(ScenarioError::Invalid(format!(
                        "--set `{text}`: the input `{name}` is not an array"
                    )));
                }
                file.inputs.insert(key, toml::Value::Float(a.value));
            }
            SetTarget::State => {
                file.initial.insert(key, a.value);
            }
        }
    }
    // A scaling applies to the value the scenario and the plain sets give, whatever their order.
    for scale in scales {
        let base = file.params.get(&scale.key).copied().or_else(|| sys.get_param(&scale.name, scale.index));
        let Some(base) = base else {
            return Err(ScenarioError::Invalid(format!(
                "--set `{}`: `{}` has no value to scale (`{}` does not report it); set it with `{}=VALUE`",
                scale.text,
                scale.key,
                sys.name(),
                scale.key
            )));
        };
        from_cli.insert(scale.key.clone(), scale.text.clone());
        file.params.insert(scale.key, base * scale.factor);
    }
    Ok(from_cli)
}

/// A `--set NAME*=FACTOR`: the parameter `NAME` (or its element `NAME[K]`) times `FACTOR`.
struct Scale {
    text: String,
    key: String,
    name: String,
    index: Option<usize>,
    factor: f64,
}

/// Reads `NAME*=FACTOR`, a parameter scaled by a factor (an ensemble's runs a hair apart, `chain.c*=1.000000001`,
/// or a change relative to whatever the scenario sets); `None` for any other form. `params` are the
/// system's parameter names (empty when it does not list them).
fn parse_scale(text: &str, params: &[String]) -> Result<Option<Scale>, ScenarioError> {
    let Some((lhs, rhs)) = text.split_once("*=") else {
        return Ok(None);
    };
    let factor = rhs.trim().parse::<f64>().ok().filter(|f| f.is_finite()).ok_or_else(|| {
        ScenarioError::Invalid(format!("--set `{text}`: the factor `{}` is not a finite number", rhs.trim()))
    })?;
    let (name, index) = parse_key(lhs).map_err(|e| {
        ScenarioError::from(system::SystemError::Key { text: text.to_string(), source: Box::new(e) })
    })?;
    if !params.is_empty() && !params.contains(&name) {
        return Err(ScenarioError::Invalid(format!(
            "--set `{text}`: `NAME*=FACTOR` scales a parameter, and `{name}` is not one; its parameters are: {}",
            list_names(params)
        )));
    }
    Ok(Some(Scale { text: text.to_string(), key: lhs.trim().to_string(), name, index, factor }))
}

/// Opens the system of a parsed scenario, applies the overrides and checks every name and value.
/// Nothing is written and nothing is run.
pub fn prepare(file: ScenarioFile, source: Source, overrides: Overrides) -> Result<Prepared, ScenarioError> {
    let origin = source.origin.clone();
    let mut file = file;
    let mut sys = system::open(&file.system, &source.base_dir).map_err(|e| ScenarioError::SystemAt {
        at: format!("{origin}: system = \"{}\"", file.system),
        source: e,
    })?;
    let from_cli = merge_overrides(&mut file, &overrides, &*sys)?;
    let name = file.name.clone().unwrap_or_else(|| source.stem.clone());
    if crate::output::folder::result_name_problem(&name).is_some() {
        return Err(ScenarioError::Invalid(format!("{origin}: name = \"{name}\": a scenario name must be non-empty and contain no `/`, since it names the result folder")));
    }
    if !(file.t_end.is_finite() && file.t_end > 0.0) {
        return Err(ScenarioError::Invalid(format!(
            "{origin}: t_end = {}: must be a positive number of seconds",
            file.t_end
        )));
    }
    set_params(&mut *sys, &file, &origin, &from_cli)?;
    let inputs = input_schedules(&*sys, &file, &origin)?;
    let mut x0 = initial_state(&*sys, &file, &origin)?;
    let mut groups = Vec::new();
    if !file.groups.is_empty() {
        let mut u0 = vec![0.0; sys.input_names().len()];
        inputs.eval(0.0, crate::solve::Side::Right, &mut u0);
        groups = apply_groups(&mut *sys, &file, &origin, &x0, &u0)?;
        sys.validate().map_err(|e| ScenarioError::SystemAt {
            at: format!("{origin}: [[group]]: the parameters are inconsistent"),
            source: e,
        })?;
        // The groups' parameters may enter the initial state.
        x0 = initial_state(&*sys, &file, &origin)?;
    }
    let settings = integrator_settings(&file, &origin, &sys.state_names())?;
    let signals = recorded_signals(&*sys, &file, &origin)?;
    let recorded: Vec<String> = signals.iter().map(|s| s.name.clone()).collect();
    let plots = plot_panels(&file, &origin, &signals, &recorded)?;
    let profiles = check_profiles(&file, &origin, &*sys, overrides.t_end.is_some())?;
    let psds = check_psds(&file, &origin, &signals, &recorded, overrides.t_end.is_some())?;
    let metrics = check_metrics(&file, &origin, &signals, &profiles, overrides.t_end.is_some())?;
    let arrays = check_arrays(&file, &origin, &*sys, &profiles, overrides.t_end.is_some())?;

    let system_path = if system::is_model_path(&file.system) {
        let p = Path::new(&file.system);
        let p = if p.is_absolute() { p.to_path_buf() } else { source.base_dir.join(p) };
        Some(std::fs::canonicalize(&p).unwrap_or(p))
    } else {
        None
    };
    Ok(Prepared {
        name,
        description: file.description.clone(),
        system_spec: file.system.clone(),
        system_path,
        system: sys,
        inputs,
        x0,
        settings,
        signals,
        plots,
        profiles,
        psds,
        metrics,
        arrays,
        groups,
        effective: file,
        source,
        overrides,
    })
}

/// Sets the `[params]` (with the `--set` overrides merged in) on `sys`: sizes first, so that
/// elements of resized arrays can be set, then checks that they are consistent. `from_cli` maps
/// the keys that came from `--set` to the argument, which errors name instead of the file.
fn set_params(
    sys: &mut dyn System,
    file: &ScenarioFile,
    origin: &str,
    from_cli: &BTreeMap<String, String>,
) -> Result<(), ScenarioError> {
    let where_param = |key: &str, value: f64| match from_cli.get(key) {
        Some(text) => format!("--set `{text}`"),
        None => format!("{origin}: [params] \"{key}\" = {value}"),
    };
    let descs = sys.params();
    let param_names: Vec<String> = descs.iter().map(|p| p.name.clone()).collect();
    let mut sets = Vec::new();
    for (key, &value) in &file.params {
        let (pname, index) =
            parse_key(key).map_err(|e| ScenarioError::SystemAt { at: where_param(key, value), source: e })?;
        if !descs.is_empty() && !param_names.contains(&pname) {
            return Err(ScenarioError::Invalid(format!(
                "{}: `{}` has no parameter `{pname}`; its parameters are: {}",
                where_param(key, value),
                sys.name(),
                list_names(&param_names)
            )));
        }
        if !value.is_finite() {
            return Err(ScenarioError::Invalid(format!(
                "{}: the value must be finite",
                where_param(key, value)
            )));
        }
        let is_size = descs.iter().any(|p| p.name == pname && p.is_size);
        sets.push((is_size, key.clone(), pname, index, value));
    }
    sets.sort_by_key(|s| !s.0);
    for (_, key, pname, index, value) in &sets {
        if let Err(e) = sys.set_param(pname, *index, *value) {
            // A known parameter that refuses the value (an index out of range, a structural
            // parameter) has said why; the other names help only when the system lists none.
            let also = if from_cli.contains_key(key) && descs.is_empty() {
                format!(
                    "; its inputs are: {}; its states are: {}",
                    list_names(&sys.input_names()),
                    list_names(&sys.state_names())
                )
            } else {
                String::new()
            };
            return Err(ScenarioError::Invalid(format!("{}: {e}{also}", where_param(key, *value))));
        }
    }
    sys.validate().map_err(|e| ScenarioError::SystemAt {
        at: format!("{origin}: [params]: the parameters are inconsistent"),
        source: e,
    })
}

/// The input schedules: every input at its default unless the scenario gives a schedule.
fn input_schedules(sys: &dyn System, file: &ScenarioFile, origin: &str) -> Result<Inputs, ScenarioError> {
    let input_names = sys.input_names();
    let mut schedules: Vec<Schedule> = sys.input_defaults().into_iter().map(Schedule::Constant).collect();
    for (key, v) in &file.inputs {
        let Some(k) = input_names.iter().position(|n| n == key) else {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [inputs] {key} = {}: `{}` has no input `{key}`; its inputs are: {}",
                value_text(v),
                sys.name(),
                list_names(&input_names)
            )));
        };
        schedules[k] = schedule_of(v).map_err(|e| ScenarioError::At {
            at: format!("{origin}: [inputs] {key} = {}", value_text(v)),
            source: Box::new(e),
        })?;
    }
    Ok(Inputs::new(schedules))
}

/// The system's initial state with the `[initial]` overrides.
fn initial_state(sys: &dyn System, file: &ScenarioFile, origin: &str) -> Result<Vec<f64>, ScenarioError> {
    let state_names = sys.state_names();
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    // By name: a stored state of the conveyor sets all of its 5211 states.
    let state_index: BTreeMap<&str, usize> =
        state_names.iter().enumerate().map(|(k, s)| (s.as_str(), k)).collect();
    for (key, &value) in &file.initial {
        let k = state_index.get(key.trim()).copied().ok_or_else(|| {
            let hint = if state_names.iter().any(|s| s.starts_with(&format!("{}[", key.trim()))) {
                format!("`{key}` is an array; give an element like `{key}[1]`")
            } else {
                format!("`{}` has no state `{key}`; its states are: {}", sys.name(), list_names(&state_names))
            };
            ScenarioError::Invalid(format!("{origin}: [initial] \"{key}\" = {value}: {hint}"))
        })?;
        if !value.is_finite() {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [initial] \"{key}\" = {value}: the value must be finite"
            )));
        }
        x0[k] = value;
    }
    Ok(x0)
}

/// Each state's nominal magnitude from `[integrator.nominal]` (1 where it names none), or empty when
/// the table is. A key is a state's name or the name of a state array, which gives all its
/// elements; a state named by both takes its own entry.
fn nominal_of_states(
    table: &BTreeMap<String, f64>,
    state_names: &[String],
    origin: &str,
) -> Result<Vec<f64>, ScenarioError> {
    if table.is_empty() {
        return Ok(Vec::new());
    }
    let mut nominal = vec![1.0; state_names.len()];
    let mut own = vec![false; state_names.len()];
    for (key, &value) in table {
        let what = format!("{origin}: [integrator.nominal] \"{key}\" = {value}");
        if !(value.is_finite() && value > 0.0) {
            return Err(ScenarioError::Invalid(format!(
                "{what}: a nominal magnitude must be a positive number"
            )));
        }
        let array = format!("{key}[");
        let mut found = false;
        for (k, name) in state_names.iter().enumerate() {
            if name == key {
                (nominal[k], own[k], found) = (value, true, true);
            } else if name.starts_with(&array) {
                if !own[k] {
                    nominal[k] = value;
                }
                found = true;
            }
        }
        if !found {
            return Err(ScenarioError::Invalid(format!(
                "{what}: no state or state array of that name; the states are: {}",
                list_names(state_names)
            )));
        }
    }
    Ok(nominal)
}

/// The integrator and recording settings of `[integrator]` and `[record]`, checked.
fn integrator_settings(
    file: &ScenarioFile,
    origin: &str,
    state_names: &[String],
) -> Result<Settings, ScenarioError> {
    let ig = &file.integrator;
    for (key, v) in [
        ("step", ig.step),
        ("max_step", ig.max_step),
        ("initial_step", ig.initial_step),
        ("event_tol", ig.event_tol),
    ] {
        if let Some(v) = v {
            positive(origin, &format!("[integrator] {key}"), v)?;
        }
    }
    if let Some(r) = ig.rtol {
        if !(r.is_finite() && r >= 0.0) {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [integrator] rtol = {r}: must be zero or a positive number"
            )));
        }
    }
    if let Some(a) = ig.atol {
        if !(a.is_finite() && a >= 0.0) {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [integrator] atol = {a}: must be zero or a positive number"
            )));
        }
    }
    let name = ig.method.unwrap_or_default();
    // A setting that the method ignores is refused rather than silently dropped.
    if name.is_fixed_step() {
        for (key, v) in [
            ("rtol", ig.rtol),
            ("atol", ig.atol),
            ("max_step", ig.max_step),
            ("initial_step", ig.initial_step),
        ] {
            if let Some(v) = v {
                return Err(ScenarioError::Invalid(format!(
                    "{origin}: [integrator] {key} = {v}: method = \"{}\" takes a fixed step, so {key} has no effect (it applies to adaptive and rodas); remove it or change the method",
                    name.name()
                )));
            }
        }
        if let Some(key) = ig.nominal.keys().next() {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [integrator.nominal] \"{key}\": method = \"{}\" takes a fixed step, so nominal magnitudes have no effect (they scale atol of adaptive and rodas); remove the table or change the method",
                name.name()
            )));
        }
    } else if let Some(v) = ig.step {
        return Err(ScenarioError::Invalid(format!(
            "{origin}: [integrator] step = {v}: method = \"{}\" chooses its own steps, so step has no effect (it applies to rk4 and verlet); remove it, or bound the steps with max_step or initial_step",
            name.name()
        )));
    }
    let method = match name {
        MethodName::Rk4 => Method::Rk4 { step: ig.step.unwrap_or(DEFAULT_RK4_STEP) },
        MethodName::Verlet => Method::Verlet { step: ig.step.unwrap_or(DEFAULT_VERLET_STEP) },
        MethodName::Adaptive | MethodName::Rodas => {
            let d = Adaptive::default();
            let a = Adaptive {
                rtol: ig.rtol.unwrap_or(d.rtol),
                atol: ig.atol.unwrap_or(d.atol),
                max_step: ig.max_step.unwrap_or(d.max_step),
                initial_step: ig.initial_step,
                nominal: nominal_of_states(&ig.nominal, state_names, origin)?,
            };
            if ig.method == Some(MethodName::Rodas) {
                Method::Rodas(a)
            } else {
                Method::Adaptive(a)
            }
        }
    };
    if let Method::Rk4 { step } | Method::Verlet { step } = method {
        if step > file.t_end {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [integrator] step = {step}: the step is longer than t_end = {}",
                file.t_end
            )));
        }
        if file.t_end / step > 1e10 {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [integrator] step = {step}: t_end / step = {:e} steps is too many",
                file.t_end / step
            )));
        }
    }
    let interval = match file.record.interval {
        Some(v) => positive(origin, "[record] interval", v)?,
        None => file.t_end / 1000.0,
    };
    if file.t_end / interval > MAX_SAMPLES {
        return Err(ScenarioError::Invalid(format!(
            "{origin}: [record] interval = {interval}: that records {:e} samples, more than {MAX_SAMPLES:e}; choose a longer interval",
            file.t_end / interval
        )));
    }
    let settings = Settings {
        method,
        t_start: 0.0,
        t_end: file.t_end,
        record_interval: interval,
        event_tol: ig.event_tol.unwrap_or(DEFAULT_EVENT_TOL),
        max_steps: ig.max_steps.unwrap_or(DEFAULT_MAX_STEPS),
    };
    settings.check().map_err(|e| ScenarioError::SolveAt { at: origin.to_string(), source: e })?;
    Ok(settings)
}

/// The recorded signals of `[record]` (every output when it names none), each output with the
/// per-unit base its model declares (computed from the parameters as set), and `[per_unit]`'s
/// bases over those.
fn recorded_signals(
    sys: &dyn System,
    file: &ScenarioFile,
    origin: &str,
) -> Result<Vec<Signal>, ScenarioError> {
    let out_names = sys.output_names();
    let out_units = sys.output_units();
    let state_names = sys.state_names();
    let state_units = sys.state_units();
    let input_names = sys.input_names();
    let input_units = sys.input_units();
    let model_bases = sys.output_bases();
    let mut signals: Vec<Signal> = Vec::new();
    let add = |signals: &mut Vec<Signal>, key: &str, s: Signal| -> Result<(), ScenarioError> {
        if signals.iter().any(|o| o.name == s.name) {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [record] {key}: `{}` is recorded twice",
                s.name
            )));
        }
        signals.push(s);
        Ok(())
    };
    let output = |k: usize| Signal {
        name: out_names[k].clone(),
        unit: out_units.get(k).cloned().unwrap_or_default(),
        source: SignalSource::Output(k),
        base: model_bases.get(k).copied().flatten(),
    };
    match &file.record.outputs {
        None => {
            for k in 0..out_names.len() {
                add(&mut signals, "outputs", output(k))?;
            }
        }
        Some(list) => {
            for name in list {
                let k = out_names.iter().position(|o| o == name).ok_or_else(|| {
                    ScenarioError::Invalid(format!(
                        "{origin}: [record] outputs = [.. \"{name}\" ..]: `{}` has no output `{name}`; its outputs are: {}",
                        sys.name(),
                        list_names(&out_names)
                    ))
                })?;
                add(&mut signals, "outputs", output(k))?;
            }
        }
    }
    for name in &file.record.states {
        let k = state_names.iter().position(|o| o == name).ok_or_else(|| {
            ScenarioError::Invalid(format!(
                "{origin}: [record] states = [.. \"{name}\" ..]: `{}` has no state `{name}`; its states are: {}",
                sys.name(),
                list_names(&state_names)
            ))
        })?;
        let unit = state_units.get(k).cloned().unwrap_or_default();
        add(
            &mut signals,
            "states",
            Signal { name: name.clone(), unit, source: SignalSource::State(k), base: None },
        )?;
    }
    for name in &file.record.inputs {
        let k = input_names.iter().position(|o| o == name).ok_or_else(|| {
            ScenarioError::Invalid(format!(
                "{origin}: [record] inputs = [.. \"{name}\" ..]: `{}` has no input `{name}`; its inputs are: {}",
                sys.name(),
                list_names(&input_names)
            ))
        })?;
        let unit = input_units.get(k).cloned().unwrap_or_default();
        add(
            &mut signals,
            "inputs",
            Signal { name: name.clone(), unit, source: SignalSource::Input(k), base: None },
        )?;
    }
    let recorded: Vec<String> = signals.iter().map(|s| s.name.clone()).collect();
    for (key, &base) in &file.per_unit {
        let Some(s) = signals.iter_mut().find(|s| &s.name == key) else {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [per_unit] {key} = {base}: `{key}` is not a recorded signal; the recorded signals are: {}",
                list_names(&recorded)
            )));
        };
        if !(base.is_finite() && base != 0.0) {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: [per_unit] {key} = {base}: a base must be a finite, non-zero number"
            )));
        }
        s.base = Some(base);
    }
    Ok(signals)
}

/// The plot panels of `[[plot]]`, one panel per recorded signal when there are none.
fn plot_panels(
    file: &ScenarioFile,
    origin: &str,
    signals: &[Signal],
    recorded: &[String],
) -> Result<Vec<PlotSpec>, ScenarioError> {
    let mut plots = Vec::new();
    if file.plots.is_empty() {
        for (k, s) in signals.iter().enumerate() {
            plots.push(PlotSpec { title: s.name.clone(), signals: vec![k], per_unit: false, window: None });
        }
    }
    for (p, panel) in file.plots.iter().enumerate() {
        let what = format!(
            "[[plot]] #{}{}",
            p + 1,
            panel.title.as_ref().map(|t| format!(" \"{t}\"")).unwrap_or_default()
        );
        if panel.signals.is_empty() {
            return Err(ScenarioError::Invalid(format!(
                "{origin}: {what}: signals = []: a panel needs at least one signal"
            )));
        }
        let mut idx = Vec::new();
        for name in &panel.signals {
            let k = signals.iter().position(|s| &s.name == name).ok_or_else(|| {
                ScenarioError::Invalid(format!(
                    "{origin}: {what}: signals = [.. \"{name}\" ..]: `{name}` is not a recorded signal; the recorded signals are: {}",
                    list_names(recorded)
                ))
            })?;
            if panel.per_unit && signals[k].base.is_none() {
                return Err(ScenarioError::Invalid(format!(
                    "{origin}: {what}: per_unit = true, but `{name}` has no base; give it one in [per_unit], or declare one in the model (`output {name}: UNIT = EXPR \"doc\" base EXPR`)"
                )));
            }
            idx.push(k);
        }
        let window = match &panel.window {
            None => None,
            Some(w) => {
                let text =
                    format!("window = [{}]", w.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", "));
                let &[a, b] = w.as_slice() else {
                    return Err(ScenarioError::Invalid(format!(
                        "{origin}: {what}: {text}: a window is two times in s, [from, to]"
                    )));
                };
                if !(a.is_finite() && b.is_finite() && (0.0..b).contains(&a)) {
                    return Err(ScenarioError::Invalid(format!(
                        "{origin}: {what}: {text}: the window must be two finite times from 0 s, the second after the first"
                    )));
                }
                Some((a, b))
            }
        };
        let title = panel.title.clone().unwrap_or_else(|| panel.signals.join(", "));
        plots.push(PlotSpec { title, signals: idx, per_unit: panel.per_unit, window });
    }
    Ok(plots)
}
