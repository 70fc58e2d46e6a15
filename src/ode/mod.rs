//! Error-controlled integrators for the models' ODEs.
//!
//! - [`taylor`]: a Taylor-series method for the mechanical oscillator m ẍ + c ẋ + k(x) = F with F
//!   held, which needs one evaluation of k and its derivatives per step — what the plant uses.
//! - `dormand_prince` (tests only): the Dormand–Prince 5(4) pair for any y' = f(t, y), the
//!   independent method the Taylor integrator is checked against.
//!
//! Both keep their step-size suggestion from one call to the next, land on the end time exactly,
//! and stop with how far they got when the model refuses a state.

#[cfg(test)]
pub mod dormand_prince;
pub mod taylor;

#[cfg(test)]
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

const SAFETY: f64 = 0.9;
const GROW_MAX: f64 = 5.0;
const SHRINK_MIN: f64 = 0.2;
/// A refused state shrinks the step by this factor.
const SHRINK_REFUSED: f64 = 0.25;

/// The step-size change the controller proposes from `root` = norm^(−1/q) of a method whose
/// error goes as h^q: a safety margin, bounded growth and shrinkage.
#[inline]
fn step_factor(root: f64) -> f64 {
    (SAFETY * root).clamp(SHRINK_MIN, GROW_MAX)
}

/// The smallest norm for which the proposal is not simply the largest growth, for a method
/// whose error goes as h^q (below it the root need not be computed).
#[inline]
fn full_growth_below(q: i32) -> f64 {
    (SAFETY / GROW_MAX).powi(q)
}

/// The bookkeeping both integrators share over one call: the time reached, the step to try
/// (landing on the end time exactly, without leaving a sliver), the controller's proposal
/// (kept across calls, not shrunk by a step clipped to land), the shrinking that localizes a
/// refused state, and the step budget.
#[derive(Debug, Clone, Copy)]
struct Stepper {
    /// Time reached [s].
    t: f64,
    t1: f64,
    /// The controller's proposal [s].
    h: f64,
    h_min: f64,
    steps: usize,
    max_steps: usize,
}

/// What to do after a refused state.
enum Refusal {
    /// Try again with a shorter step.
    Retry,
    /// The step is as short as it gets: stop at `t`.
    GiveUp,
}

impl Stepper {
    /// From t0 to t1, starting with the proposal `h_next` kept from the last call, or with
    /// `h_initial` when there is none yet (0).
    fn new(t0: f64, t1: f64, h_next: f64, h_initial: f64, max_steps: usize) -> Self {
        Stepper {
            t: t0,
            t1,
            h: if h_next > 0.0 { h_next } else { h_initial },
            h_min: (t1 - t0) * 1e-10,
            steps: 0,
            max_steps,
        }
    }

    /// The next step to try and whether it lands on t1; `None` when the budget is spent.
    #[inline]
    fn next(&mut self) -> Option<(f64, bool)> {
        if self.steps >= self.max_steps {
            return None;
        }
        self.steps += 1;
        let remaining = self.t1 - self.t;
        let last = self.h * 1.01 >= remaining;
        Some((if last { remaining } else { self.h }, last))
    }

    /// Takes an accepted step of `h_try` with the controller's `factor`; true once at t1.
    #[inline]
    fn accept(&mut self, h_try: f64, last: bool, factor: f64) -> bool {
        if last {
            self.t = self.t1;
            self.h = self.h.max(h_try * factor);
        } else {
            self.t += h_try;
            self.h = h_try * factor;
        }
        last
    }

    /// A step the error control rejected.
    #[inline]
    fn reject(&mut self, h_try: f64, factor: f64) {
        self.h = h_try * factor.min(1.0);
    }

    /// A step whose state the model refused.
    #[inline]
    fn refuse(&mut self, h_try: f64) -> Refusal {
        if h_try <= self.h_min {
            self.h = h_try;
            Refusal::GiveUp
        } else {
            self.h = (h_try * SHRINK_REFUSED).max(self.h_min);
            Refusal::Retry
        }
    }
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
