//! # standstill-control
//!
//! Turns a model of `standstill-dynamics` into a controller and judges it. The API is in
//! public modules by topic, each item at one path (`standstill_control::riccati::dlqr`);
//! the root holds only the error type [`ControlError`] and [`Complex64`]:
//!
//! - [`analysis`]: eigenvalues, spectral radius, controllability, stabilizability;
//! - [`margins`]: a SISO loop's gain, phase, delay, stability and disk margins;
//! - [`riccati`]: `dare`/`dlqr`, `care`/`lqr`, descriptor forms, integral augmentation;
//! - [`placement`]: pole placement, `place` and the robust multi-input `place_robust`;
//! - [`bounds`]: the null-controllable region under an input limit, which nothing beats;
//! - [`estimation`]: the steady-state Kalman filters `dlqe` and `lqe`, by duality;
//! - [`digital`]: a model's discrete LQR and Kalman gains in one call, Bryson's rule;
//! - [`constrained`]: MPC as a QP, the invariant ellipsoid, the MPC-vs-DLQR comparison;
//! - [`simulation`]: `simulate`, the nonlinear closed loop with limits, noise and delay;
//! - [`metrics`]: the `Metrics` of a run, the paper's two costs, `settling_time`;
//! - [`recovery`]: the recovered/fell verdict and the largest recoverable disturbance;
//! - [`batch`]: many judged runs over rayon, bit-identical whatever the thread count;
//! - [`optimize`]: the genetic algorithm, pattern search and their hybrid;
//! - [`design`]: the paper's design problems on them (`design_pendulum`, `design_dlqr`).
//!
//! The paper's claims are reproduced in the `standstill-paper` crate, on these tools.
//!
//! **Module dependencies** run one way, each module using only those before it:
//! `error` → `linalg` (private) → `analysis` → `margins` → `riccati` → `placement` →
//! `bounds` → `estimation` → `digital` → `constrained` → `simulation` →
//! `metrics` → `recovery` → `batch` → `optimize` → `design`. In particular the
//! simulator knows nothing of how its runs are scored or judged.
//!
//! # Example
//! ```
//! use nalgebra::DMatrix;
//! use standstill_control::analysis::{TimeDomain, is_stable};
//! use standstill_control::riccati::dlqr;
//! // A double integrator sampled at 0.1 s, regulated by the DLQR.
//! let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
//! let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
//! let design = dlqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1), None)?;
//! assert!(is_stable(&(&a - &b * &design.k), TimeDomain::Discrete)?);
//! # Ok::<(), standstill_control::ControlError>(())
//! ```
#![forbid(unsafe_code)]

mod error;
mod linalg;

pub mod analysis;
pub mod batch;
pub mod bounds;
pub mod constrained;
pub mod design;
pub mod digital;
pub mod estimation;
pub mod margins;
pub mod metrics;
pub mod optimize;
pub mod placement;
pub mod recovery;
pub mod riccati;
pub mod simulation;

pub use error::ControlError;

/// Complex numbers, as used for poles and eigenvalues.
pub use num_complex::Complex64;
