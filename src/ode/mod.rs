//! Error-controlled integrators for the models' ODEs.
//!
//! - [`dormand_prince`]: the Dormand–Prince 5(4) pair for any y' = f(t, y) — the general tool.
//! - [`taylor`]: a Taylor-series method for the mechanical oscillator m ẍ + c ẋ + k(x) = F with F
//!   held, which needs one evaluation of k and its derivatives per step — the plant's fast path.
//!
//! Both keep their step-size suggestion from one call to the next, land on the end time exactly,
//! and stop with how far they got when the model refuses a state.

pub mod dormand_prince;
pub mod taylor;

pub use dormand_prince::DormandPrince;
pub use taylor::TaylorOscillator;

use nalgebra::SVector;

/// Absolute and relative error bounds per component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance<const N: usize> {
    pub relative: f64,
    pub absolute: SVector<f64, N>,
}

/// Where an integration stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct Stopped<const N: usize, E> {
    /// Time [s] of the last accepted step.
    pub t: f64,
    /// State at `t`.
    pub y: SVector<f64, N>,
    pub reason: StopReason<E>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum StopReason<E> {
    /// The right-hand side refused a state, even with the smallest allowed step.
    Refused(E),
    /// The step-count budget of one call ran out.
    TooManySteps(usize),
}

/// Counts of one call's work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Work {
    pub accepted: usize,
    pub rejected: usize,
    pub evaluations: usize,
}

/// Norm of an error estimate `err` scaled by the tolerance (RMS over the components).
pub fn error_norm<const N: usize>(
    tolerance: &Tolerance<N>,
    y: &SVector<f64, N>,
    y_new: &SVector<f64, N>,
    err: &SVector<f64, N>,
) -> f64 {
    let mut sum = 0.0;
    for i in 0..N {
        let scale = tolerance.absolute[i] + tolerance.relative * y[i].abs().max(y_new[i].abs());
        let r = err[i] / scale;
        sum += r * r;
    }
    (sum / N as f64).sqrt()
}
