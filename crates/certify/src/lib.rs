//! Certified regions of attraction of saturated linear state feedback, by semidefinite
//! programming with clarabel's PSD cone.
//!
//! The plant is discrete, `x[k+1] = A x[k] + b u[k]` with one input, `|u| <= u_max`, and
//! the law is `u = sat(-K x)`. [`certified_ellipsoid`] finds the largest ellipsoid
//! `E = {x : x' Q^-1 x <= 1}` (largest along a chosen direction) that the saturated loop
//! provably keeps and drives to the origin; [`region_maximizing_gain`] makes the gain a
//! variable too and returns the gain whose certified ellipsoid is largest.
//!
//! # The certificate (auxiliary gain, generalized sector: Hu and Lin)
//!
//! Let `H` be a second gain with `|H x| <= u_max` on all of `E`. For one input, whenever
//! `|H x| <= u_max` the saturated input `sat(-K x)` lies between `-K x` and `-H x` (if
//! `-K x` is within the limit it is its own saturation; if not, the limit it is clipped to
//! lies between `-K x` and `-H x`, which is within the limit). So the next state is a
//! convex combination of the two vertex systems `(A - b K) x` and `(A - b H) x`. If both
//! vertices decrease the quadratic `V(x) = x' P x` (`P = Q^-1`) by the factor
//! `1 - margin`, so does every convex combination (`V` is convex), `E` is invariant and
//! every trajectory from it converges to the origin.
//!
//! With `Y = H Q` these conditions are linear matrix inequalities in `(Q, Y)`:
//!
//! ```text
//! [[(1 - margin) Q, (A Q + b V)'], [A Q + b V, Q]] >= 0   for V in {-K Q, -Y}   (decrease)
//! [[u_max^2, Y], [Y', Q]] >= 0                                                   (|H x| <= u_max on E)
//! [[1, alpha d'], [alpha d, Q]] >= 0                                             (alpha d in E)
//! ```
//!
//! and `alpha` is maximized. The first is, by its Schur complement,
//! `A_V' P A_V <= (1 - margin) P` with `A_V = A + b V Q^-1`: the **strictness margin** is
//! a guaranteed relative decrease of `V` per step (default `1e-4`), which makes the
//! decrease strict without depending on the units of the state. With `Y = K Q` (so
//! `H = K`) the two vertices coincide and the LMIs describe the largest Lyapunov
//! ellipsoid on which the feedback never saturates, the closed-form certificate of
//! `standstill_control::constrained::invariant_ellipsoid`; a free `Y` can only enlarge it.
//!
//! For [`region_maximizing_gain`] the first vertex is a free `W = -K Q` beside `Y`, and
//! the gain is `K = -W Q^-1`.
//!
//! # What is checked after the solve
//!
//! The solver's answer is not taken on trust. Every LMI is evaluated at the returned
//! variables and its smallest eigenvalue must be at least `-tolerance` (relative to the
//! matrix's size); then the ellipsoid is rebuilt from `Q` alone in floating point:
//! `P = Q^-1` by Cholesky, `H = Y P`, `Q` shrunk (if the solver's rounding left
//! `H Q H'` a hair above `u_max^2`) so that `|H x| <= u_max` holds exactly on `E`, each
//! vertex's decrease factor `max_x V(A_V x) / V(x)` computed as a squared spectral norm,
//! which must be below 1, and `alpha = 1 / sqrt(d' P d)` recomputed from `P`.
//!
//! Boxes `|x_i| <= limit` ([`CertifyOptions::state_bounds`]) add the LMIs
//! `Q_ii <= limit^2`, and the rebuilt `Q` is shrunk to meet them exactly too.
//!
//! The certificate is for the **linear** (linearized, discretized) plant. On the
//! nonlinear bicycle it holds only where the linearization does: unbounded, the DLQR's
//! ellipsoid of the paper's motor model stretches to 77 deg of roll along its long axes
//! and most states on its boundary fall; boxed to 10 deg of roll and 30 deg of pendulum
//! angle, every one of thousands of sampled states recovers in the tests (the crate's
//! README has the figures).
//!
//! # Example
//! ```
//! use nalgebra::{DMatrix, DVector};
//! use standstill_certify::certified_ellipsoid;
//! // x+ = 1.1 x + u, |u| <= 1, u = sat(-0.6 x): the region of attraction is
//! // |x| < 1 / (1.1 - 1) = 10.
//! let a = DMatrix::from_element(1, 1, 1.1);
//! let b = DMatrix::from_element(1, 1, 1.0);
//! let k = DMatrix::from_element(1, 1, 0.6);
//! let e = certified_ellipsoid(&a, &b, &k, 1.0, &DVector::from_element(1, 1.0))?;
//! assert!(e.alpha < 10.0 && e.alpha > 9.9);
//! # Ok::<(), standstill_certify::CertifyError>(())
//! ```

#![forbid(unsafe_code)]

// Names the system OpenBLAS so that it is linked: clarabel's PSD cone calls BLAS and
// LAPACK, and `openblas-src` (feature `system`) provides them from libopenblas.
extern crate openblas_src;

mod comparison;
mod error;
mod plant;
mod plot;
mod sdp;

pub use comparison::{
    Bound, ControllerRecovery, MechanismComparison, MechanismRow, PLANE_CAP, PlaneSlice,
    mechanism_comparison,
};
pub use error::CertifyError;
pub use plant::{DiscretePlant, discrete_motor_plant, dlqr_gain};
pub use plot::{plane_file_name, plane_svg};
pub use sdp::{
    Auxiliary, CertifiedEllipsoid, CertifyOptions, SdpStatus, certified_ellipsoid,
    certified_ellipsoid_with, region_maximizing_gain, region_maximizing_gain_with,
};
