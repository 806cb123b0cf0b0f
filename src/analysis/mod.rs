//! Analyses of models and results: headline metrics of a run ([`metrics`]), two result folders
//! side by side ([`compare`]), natural frequencies of the chain ([`modes`]), power spectral
//! densities of recorded signals ([`psd`]), friction coefficients from test data ([`identify`])
//! the torque-speed curve of a motor model ([`motor_curve`]) and a motor's equivalent circuit fitted
//! to its datasheet ([`motor_fit`]), both on the steady-state circuit of [`circuit`].
//!
//! This folder may depend on [`crate::output`], [`crate::solve`] and [`crate::system`].

pub mod circuit;
pub mod compare;
mod error;
pub mod identify;
pub mod metrics;
pub mod modes;
pub mod motor_curve;
pub mod motor_fit;
pub mod psd;
pub mod results;

pub use error::AnalysisError;
