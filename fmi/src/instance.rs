//! One FMU instance in safe Rust: FMI 2.0 Model Exchange's modes, variables and events over an
//! `afc_runtime::Model`. The C functions of `crate::ffi` only convert pointers and call these
//! methods, so everything an importer can do to an instance is testable without a shared library.

use afc_runtime::Model;

use crate::variables::{Causality, Role, Variability, Variables};

/// FMI 2.0's Model Exchange modes (the standard's state machine, section 3.2.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Instantiated,
    Initialization,
    Event,
    ContinuousTime,
    Terminated,
}

/// What `fmi2NewDiscreteStates` reports back.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventUpdate {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub values_of_continuous_states_changed: bool,
}

/// An error that the C layer logs and turns into `fmi2Error`.
#[derive(Clone, Debug, PartialEq)]
pub struct FmiError(pub String);

impl std::fmt::Display for FmiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The values an instance computes from `(t, x, u)`, kept until one of them changes.
#[derive(Clone, Debug, Default)]
struct Cache {
    derivatives: Option<Vec<f64>>,
    outputs: Option<Vec<f64>>,
    array_outputs: Vec<Option<Vec<f64>>>,
}

/// An FMU instance: the model with its parameters and discrete variables, the time, state and
/// inputs the importer gave it, and the event functions' values at the last event.
#[derive(Debug)]
pub struct Instance {
    model: Box<dyn Model>,
    make: fn() -> Box<dyn Model>,
    vars: Variables,
    mode: Mode,
    t: f64,
    x: Vec<f64>,
    u: Vec<f64>,
    /// The state is the model's initial state for the current parameters (not yet set by the
    /// importer and not stale after a parameter change).
    x_current: bool,
    /// Each event function after the last event (or initialization): event `k` fires when its
    /// function goes from below zero to zero or above, as in afc's own integrators.
    g_ref: Vec<f64>,
    cache: Cache,
    /// Events applied, with their descriptions, since the log was last taken.
    log: Vec<String>,
}

impl Instance {
    /// A new instance of the model that `make` builds, in the Instantiated mode.
    pub fn new(make: fn() -> Box<dyn Model>) -> Instance {
        let model = make();
        let vars = Variables::of(&*model);
        let n = model.n_states();
        let u = model.inputs().iter().map(|i| i.default).collect();
        let g_ref = vec![0.0; model.n_events()];
        let cache = Cache { array_outputs: vec![None; model.array_outputs().len()], ..Cache::default() };
        Instance {
            model,
            make,
            vars,
            mode: Mode::Instantiated,
            t: 0.0,
            x: vec![0.0; n],
            u,
            x_current: false,
            g_ref,
            cache,
            log: Vec::new(),
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn variables(&self) -> &Variables {
        &self.vars
    }

    pub fn n_states(&self) -> usize {
        self.x.len()
    }

    pub fn n_events(&self) -> usize {
        self.g_ref.len()
    }

    /// The descriptions of the events applied since the last call.
    pub fn take_log(&mut self) -> Vec<String> {
        std::mem::take(&mut self.log)
    }

    fn expect(&self, allowed: &[Mode], what: &str) -> Result<(), FmiError> {
        if allowed.contains(&self.mode) {
            Ok(())
        } else {
            Err(FmiError(format!("{what} is not allowed in the {:?} mode", self.mode)))
        }
    }

    fn changed(&mut self) {
        self.cache.derivatives = None;
        self.cache.outputs = None;
        for a in &mut self.cache.array_outputs {
            *a = None;
        }
    }

    /// Before the end of initialization the state follows the parameters.
    fn refresh_initial_state(&mut self) {
        if !self.x_current && matches!(self.mode, Mode::Instantiated | Mode::Initialization) {
            self.model.initial_state(&mut self.x);
            self.x_current = true;
            self.changed();
        }
    }

    // Modes.

    pub fn setup_experiment(&mut self, start_time: f64) -> Result<(), FmiError> {
        self.expect(&[Mode::Instantiated], "fmi2SetupExperiment")?;
        self.t = start_time;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.expect(&[Mode::Instantiated], "fmi2EnterInitializationMode")?;
        self.model.validate().map_err(FmiError)?;
        self.mode = Mode::Initialization;
        Ok(())
    }

    /// Ends initialization: the initial state at the final parameters, the `held` timers started,
    /// the event functions' reference values; the instance is then in the Event mode.
    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.expect(&[Mode::Initialization], "fmi2ExitInitializationMode")?;
        self.model.validate().map_err(FmiError)?;
        self.refresh_initial_state();
        self.model.init_events(self.t, &self.x, &self.u);
        self.model.event_values(self.t, &self.x, &self.u, &mut self.g_ref);
        self.changed();
        self.mode = Mode::Event;
        Ok(())
    }

    pub fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        self.expect(&[Mode::ContinuousTime, Mode::Event], "fmi2EnterEventMode")?;
        self.mode = Mode::Event;
        Ok(())
    }

    pub fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        self.expect(&[Mode::Event], "fmi2EnterContinuousTimeMode")?;
        self.mode = Mode::ContinuousTime;
        Ok(())
    }

    /// Applies every event whose function went from below zero to zero or above since the last
    /// event, then takes the functions' values after the change as the new reference. A function
    /// of an applied event that is below zero only by round-off afterwards is taken as zero, so the
    /// event does not fire again at once (afc's integrators do the same).
    pub fn new_discrete_states(&mut self) -> Result<EventUpdate, FmiError> {
        self.expect(&[Mode::Event], "fmi2NewDiscreteStates")?;
        let mut g = vec![0.0; self.g_ref.len()];
        self.model.event_values(self.t, &self.x, &self.u, &mut g);
        let fired: Vec<usize> = (0..g.len()).filter(|&k| self.g_ref[k] < 0.0 && g[k] >= 0.0).collect();
        let scale: Vec<f64> = self.g_ref.iter().zip(&g).map(|(a, b)| a.abs().max(b.abs())).collect();
        for &k in &fired {
            self.model.apply_event(k, self.t, &self.x, &self.u);
            let what = self.model.events().get(k).copied().unwrap_or("event");
            self.log.push(format!("t = {} s: {what}", self.t));
        }
        self.model.event_values(self.t, &self.x, &self.u, &mut self.g_ref);
        for &k in &fired {
            if self.g_ref[k] < 0.0 && self.g_ref[k] > -1e-9 * scale[k] {
                self.g_ref[k] = 0.0;
            }
        }
        if !fired.is_empty() {
            self.changed();
        }
        Ok(EventUpdate::default())
    }

    pub fn completed_integrator_step(&mut self) -> Result<(), FmiError> {
        self.expect(&[Mode::ContinuousTime], "fmi2CompletedIntegratorStep")
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        self.expect(&[Mode::Event, Mode::ContinuousTime, Mode::Initialization], "fmi2Terminate")?;
        self.mode = Mode::Terminated;
        Ok(())
    }

    /// Back to the Instantiated mode with the model's exported parameters.
    pub fn reset(&mut self) {
        *self = Instance::new(self.make);
    }

    // Continuous-time interface.

    pub fn set_time(&mut self, t: f64) -> Result<(), FmiError> {
        self.expect(&[Mode::Event, Mode::ContinuousTime], "fmi2SetTime")?;
        if t != self.t {
            self.t = t;
            self.changed();
        }
        Ok(())
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError> {
        self.expect(&[Mode::Event, Mode::ContinuousTime], "fmi2SetContinuousStates")?;
        self.check_len("fmi2SetContinuousStates", x.len())?;
        self.x.copy_from_slice(x);
        self.changed();
        Ok(())
    }

    pub fn continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError> {
        self.check_len("fmi2GetContinuousStates", x.len())?;
        self.refresh_initial_state();
        x.copy_from_slice(&self.x);
        Ok(())
    }

    pub fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
        self.check_len("fmi2GetDerivatives", dx.len())?;
        dx.copy_from_slice(self.derivative_values());
        Ok(())
    }

    pub fn event_indicators(&mut self, g: &mut [f64]) -> Result<(), FmiError> {
        if g.len() != self.g_ref.len() {
            return Err(FmiError(format!(
                "fmi2GetEventIndicators: the model has {} event indicators, not {}",
                self.g_ref.len(),
                g.len()
            )));
        }
        self.refresh_initial_state();
        self.model.event_values(self.t, &self.x, &self.u, g);
        Ok(())
    }

    fn check_len(&self, what: &str, len: usize) -> Result<(), FmiError> {
        if len == self.x.len() {
            Ok(())
        } else {
            Err(FmiError(format!("{what}: the model has {} states, not {len}", self.x.len())))
        }
    }

    fn derivative_values(&mut self) -> &[f64] {
        self.refresh_initial_state();
        if self.cache.derivatives.is_none() {
            let mut dx = vec![0.0; self.x.len()];
            self.model.rhs(self.t, &self.x, &self.u, &mut dx);
            self.cache.derivatives = Some(dx);
        }
        self.cache.derivatives.as_deref().unwrap_or(&[])
    }

    // Variables by value reference.

    /// `fmi2GetReal` of one variable.
    pub fn get_real(&mut self, vr: usize) -> Result<f64, FmiError> {
        let role = match self.vars.list.get(vr) {
            Some(v) => v.role.clone(),
            None => return Err(self.unknown(vr)),
        };
        self.refresh_initial_state();
        Ok(match role {
            Role::State(i) => self.x[i],
            Role::Derivative(i) => self.derivative_values()[i],
            Role::Input(j) => self.u[j],
            Role::Output(k) => {
                if self.cache.outputs.is_none() {
                    let mut y = vec![0.0; self.model.outputs().len()];
                    self.model.eval_outputs(self.t, &self.x, &self.u, &mut y);
                    self.cache.outputs = Some(y);
                }
                self.cache.outputs.as_ref().map_or(f64::NAN, |y| y[k])
            }
            Role::ArrayOutput { k, i } => {
                if self.cache.array_outputs[k].is_none() {
                    let mut y = vec![0.0; self.model.array_output_len(k)];
                    self.model.eval_array_output(k, self.t, &self.x, &self.u, &mut y);
                    self.cache.array_outputs[k] = Some(y);
                }
                self.cache.array_outputs[k].as_ref().map_or(f64::NAN, |y| y[i])
            }
            Role::Param { name, index } => self.model.get(name, index).unwrap_or(f64::NAN),
            Role::Size { name } => self.model.get(name, None).unwrap_or(f64::NAN),
            Role::Discrete(j) => {
                let mut d = vec![0.0; self.model.discretes().len()];
                self.model.discrete_values(&mut d);
                d[j]
            }
        })
    }

    /// `fmi2SetReal` of one variable: parameters before the end of initialization, inputs in
    /// every mode but Terminated. Everything else is computed by the model.
    pub fn set_real(&mut self, vr: usize, value: f64) -> Result<(), FmiError> {
        let v = match self.vars.list.get(vr) {
            Some(v) => v.clone(),
            None => return Err(self.unknown(vr)),
        };
        match v.role {
            Role::Input(j) => {
                self.expect(
                    &[Mode::Instantiated, Mode::Initialization, Mode::Event, Mode::ContinuousTime],
                    "fmi2SetReal of an input",
                )?;
                if self.u[j] != value {
                    self.u[j] = value;
                    self.changed();
                }
                Ok(())
            }
            Role::Param { name, index } => {
                self.expect(&[Mode::Instantiated, Mode::Initialization], "fmi2SetReal of a parameter")?;
                self.model.set(name, index, value).map_err(|e| FmiError(format!("{}: {e}", v.name)))?;
                // The initial state depends on the parameters.
                self.x_current = false;
                self.changed();
                Ok(())
            }
            _ => Err(FmiError(format!(
                "{} is {} and {}: the model computes it, the environment cannot set it",
                v.name,
                match v.causality {
                    Causality::Output => "an output",
                    _ => "local",
                },
                match v.variability {
                    Variability::Constant => "constant",
                    Variability::Discrete => "discrete",
                    _ => "continuous",
                }
            ))),
        }
    }

    fn unknown(&self, vr: usize) -> FmiError {
        FmiError(format!(
            "there is no Real variable with value reference {vr} (the FMU has {})",
            self.vars.list.len()
        ))
    }
}
