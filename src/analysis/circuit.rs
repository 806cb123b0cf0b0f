//! The steady-state equivalent circuit of the induction motor (docs/physics.md §2): the stator branch
//! `R_s + jX_ls`, the magnetising branch `jX_m` and the rotor branch `R_r/s + jX_lr`, per phase of
//! the star equivalent, at rated voltage and frequency. `afc motor-curve` plots it beside the settled
//! dynamic model and `afc motor-fit` fits its values to a datasheet.

use nalgebra::Complex;

use super::AnalysisError;
use crate::system::System;

/// The motor's equivalent-circuit data: ohms per phase of the star equivalent at rated frequency,
/// the rated line voltage (V, RMS), the rated frequency (Hz) and the number of poles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circuit {
    pub r_s: f64,
    pub x_ls: f64,
    pub r_r: f64,
    pub x_lr: f64,
    pub x_m: f64,
    pub v_rated: f64,
    pub f_rated: f64,
    pub poles: f64,
}

/// The circuit at one slip: what a datasheet lists for an operating point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Operating {
    /// Electromagnetic torque, N m.
    pub torque: f64,
    /// RMS stator (line) current, A.
    pub current: f64,
    /// cos of the angle between phase voltage and current.
    pub power_factor: f64,
    /// Electrical input power, W.
    pub input_power: f64,
}

impl Circuit {
    /// Reads the circuit from a system's parameters (`R_s`, `X_ls`, `R_r`, `X_lr`, `X_m`, `V_rated`,
    /// `f_rated`, `P`), as `induction_motor_em` names them.
    pub fn read(sys: &dyn System) -> Result<Circuit, AnalysisError> {
        let get =
            |n: &str| sys.get_param(n, None).ok_or_else(|| AnalysisError::NoMotorParameter(n.to_string()));
        Ok(Circuit {
            r_s: get("R_s")?,
            x_ls: get("X_ls")?,
            r_r: get("R_r")?,
            x_lr: get("X_lr")?,
            x_m: get("X_m")?,
            v_rated: get("V_rated")?,
            f_rated: get("f_rated")?,
            poles: get("P")?,
        })
    }

    /// Synchronous mechanical speed, rad/s.
    pub fn w_sync(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.f_rated * 2.0 / self.poles
    }

    fn v_phase(&self) -> f64 {
        self.v_rated / 3f64.sqrt()
    }

    /// The operating point at slip `s` (0 < s; 1 is standstill).
    pub fn operating(&self, s: f64) -> Operating {
        let v = Complex::new(self.v_phase(), 0.0);
        let z_m = Complex::new(0.0, self.x_m);
        let z_r = Complex::new(self.r_r / s, self.x_lr);
        let z = Complex::new(self.r_s, self.x_ls) + z_m * z_r / (z_m + z_r);
        let i_s = v / z;
        let i_r = i_s * z_m / (z_m + z_r);
        Operating {
            torque: 3.0 * i_r.norm_sqr() * self.r_r / s / self.w_sync(),
            current: i_s.norm(),
            power_factor: z.re / z.norm(),
            input_power: 3.0 * (v * i_s.conj()).re,
        }
    }

    /// Torque (N m) and RMS stator current (A) at slip `s` and rated voltage and frequency.
    pub fn at(&self, s: f64) -> (f64, f64) {
        let p = self.operating(s);
        (p.torque, p.current)
    }

    /// The breakdown (pull-out) torque in N m and the slip where it occurs. Seen from the rotor
    /// branch, the stator and magnetising branches are a Thevenin source `V_th`, `R_th + jX_th`; the
    /// air-gap power `|I_r|^2 R_r/s` is then largest where `R_r/s` equals `|R_th + j(X_th + X_lr)|`
    /// (maximum power transfer), which gives both in closed form.
    pub fn breakdown(&self) -> (f64, f64) {
        let z_m = Complex::new(0.0, self.x_m);
        let z_s = Complex::new(self.r_s, self.x_ls);
        let v_th = Complex::new(self.v_phase(), 0.0) * z_m / (z_s + z_m);
        let z_th = z_s * z_m / (z_s + z_m);
        let k = z_th.re.hypot(z_th.im + self.x_lr);
        let torque = 3.0 * v_th.norm_sqr() / (2.0 * self.w_sync() * (z_th.re + k));
        (torque, self.r_r / k)
    }
}
