//! Analyses of models and results: natural frequencies of the chain ([`modes`]), power spectral
//! densities of recorded signals ([`psd`]), friction coefficients from test data ([`identify`])
//! and the torque-speed curve of a motor model ([`motor_curve`]).
//!
//! This folder may depend on [`crate::output`], [`crate::solve`] and [`crate::system`].

mod error;
pub mod identify;
pub mod modes;
pub mod motor_curve;
pub mod psd;

pub use error::AnalysisError;
