//! The Dormand–Prince 5(4) pair with the 5th-order solution propagated, FSAL, and a step-size
//! controller that keeps its suggestion from one call to the next (so a sequence of short
//! communication steps costs no more than the accuracy demands, and one long step is as accurate
//! as many short ones). A right-hand side may refuse a state (a stiffness model out of range): the
//! step is then shrunk until the refusal is localized.

use super::{
    Refusal, Stepper, StopReason, Stopped, Tolerance, Work, error_norm, full_growth_below,
    step_factor,
};
use nalgebra::SVector;

/// Dormand & Prince (1980), "A family of embedded Runge–Kutta formulae": nodes, stage weights,
/// 5th-order weights and the difference between the 5th- and 4th-order weights.
mod tableau {
    pub const C: [f64; 6] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    pub const A2: [f64; 1] = [1.0 / 5.0];
    pub const A3: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
    pub const A4: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
    pub const A5: [f64; 4] = [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
    ];
    pub const A6: [f64; 5] = [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ];
    /// 5th-order weights (also the last stage's coefficients: first same as last).
    pub const B: [f64; 6] = [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ];
    /// B − B̂ (4th order), including the FSAL stage.
    pub const E: [f64; 7] = [
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ];
}

/// Dormand–Prince 5(4) with step-size memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DormandPrince<const N: usize> {
    pub tolerance: Tolerance<N>,
    /// Step size [s] the controller proposes for the next step (0: not yet known).
    pub h_next: f64,
    /// Step size [s] to start with when nothing is known.
    pub h_initial: f64,
    /// Budget of accepted + rejected steps per call (keeps absurd requests from hanging).
    pub max_steps: usize,
}

impl<const N: usize> DormandPrince<N> {
    pub fn new(tolerance: Tolerance<N>, h_initial: f64) -> Self {
        DormandPrince {
            tolerance,
            h_next: 0.0,
            h_initial,
            max_steps: 1_000_000,
        }
    }

    /// Integrates y' = f(t, y) from (t0, y0) to t1 > t0, landing on t1 exactly.
    pub fn integrate<E>(
        &mut self,
        mut f: impl FnMut(f64, &SVector<f64, N>) -> Result<SVector<f64, N>, E>,
        t0: f64,
        y0: SVector<f64, N>,
        t1: f64,
        work: &mut Work,
    ) -> Result<SVector<f64, N>, Stopped<N, E>> {
        use tableau::*;
        let mut y = y0;
        let stop = |t: f64, y: SVector<f64, N>, reason| Stopped { t, y, reason };
        work.evaluations += 1;
        let mut k1 = match f(t0, &y) {
            Ok(k) => k,
            Err(e) => return Err(stop(t0, y, StopReason::Refused(e))),
        };
        let mut s = Stepper::new(t0, t1, self.h_next, self.h_initial, self.max_steps);
        loop {
            let Some((h_try, last)) = s.next() else {
                return Err(stop(s.t, y, StopReason::TooManySteps(s.steps)));
            };
            let t = s.t;
            let stages = (|| -> Result<_, E> {
                let k2 = f(t + C[0] * h_try, &(y + k1 * (h_try * A2[0])))?;
                let k3 = f(t + C[1] * h_try, &(y + (k1 * A3[0] + k2 * A3[1]) * h_try))?;
                let k4 = f(
                    t + C[2] * h_try,
                    &(y + (k1 * A4[0] + k2 * A4[1] + k3 * A4[2]) * h_try),
                )?;
                let k5 = f(
                    t + C[3] * h_try,
                    &(y + (k1 * A5[0] + k2 * A5[1] + k3 * A5[2] + k4 * A5[3]) * h_try),
                )?;
                let k6 = f(
                    t + C[4] * h_try,
                    &(y + (k1 * A6[0] + k2 * A6[1] + k3 * A6[2] + k4 * A6[3] + k5 * A6[4]) * h_try),
                )?;
                let y_new = y + (k1 * B[0] + k3 * B[2] + k4 * B[3] + k5 * B[4] + k6 * B[5]) * h_try;
                let k7 = f(t + h_try, &y_new)?;
                let err =
                    (k1 * E[0] + k3 * E[2] + k4 * E[3] + k5 * E[4] + k6 * E[5] + k7 * E[6]) * h_try;
                Ok((y_new, k7, err))
            })();
            match stages {
                Ok((y_new, k7, err)) => {
                    work.evaluations += 6;
                    let norm = error_norm(&self.tolerance, &y, &y_new, &err);
                    let factor = if norm <= full_growth_below(5) {
                        step_factor(f64::INFINITY)
                    } else {
                        step_factor(norm.powf(-0.2))
                    };
                    if norm <= 1.0 && y_new.iter().all(|v| v.is_finite()) {
                        work.accepted += 1;
                        y = y_new;
                        k1 = k7;
                        if s.accept(h_try, last, factor) {
                            self.h_next = s.h;
                            return Ok(y);
                        }
                    } else {
                        work.rejected += 1;
                        s.reject(h_try, factor);
                    }
                }
                Err(e) => {
                    work.rejected += 1;
                    if let Refusal::GiveUp = s.refuse(h_try) {
                        self.h_next = s.h;
                        return Err(stop(s.t, y, StopReason::Refused(e)));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn oscillator(omega: f64) -> impl FnMut(f64, &Vector2<f64>) -> Result<Vector2<f64>, ()> {
        move |_t, y| Ok(Vector2::new(y[1], -omega * omega * y[0]))
    }

    fn solver(rtol: f64) -> DormandPrince<2> {
        DormandPrince::new(
            Tolerance {
                relative: rtol,
                absolute: Vector2::new(rtol, rtol),
            },
            1e-3,
        )
    }

    #[test]
    fn harmonic_oscillator_meets_its_tolerance() {
        let mut dp = solver(1e-10);
        let mut w = Work::default();
        let y = dp
            .integrate(oscillator(2.0), 0.0, Vector2::new(1.0, 0.0), 10.0, &mut w)
            .unwrap();
        assert!((y[0] - (20.0f64).cos()).abs() < 1e-8, "{}", y[0]);
        assert!((y[1] + 2.0 * (20.0f64).sin()).abs() < 2e-8, "{}", y[1]);
    }

    #[test]
    fn error_falls_with_the_tolerance() {
        let exact = (20.0f64).cos();
        let err = |rtol| {
            let mut w = Work::default();
            let y =
                solver(rtol).integrate(oscillator(2.0), 0.0, Vector2::new(1.0, 0.0), 10.0, &mut w);
            (y.unwrap()[0] - exact).abs()
        };
        assert!(err(1e-10) < err(1e-6) / 100.0);
    }

    #[test]
    fn one_long_call_equals_many_short_ones() {
        let mut long = solver(1e-11);
        let mut w = Work::default();
        let y_long = long
            .integrate(oscillator(3.0), 0.0, Vector2::new(1.0, 0.0), 1.0, &mut w)
            .unwrap();
        let mut short = solver(1e-11);
        let mut y = Vector2::new(1.0, 0.0);
        for k in 0..1000 {
            let (a, b) = (k as f64 * 1e-3, (k + 1) as f64 * 1e-3);
            y = short.integrate(oscillator(3.0), a, y, b, &mut w).unwrap();
        }
        assert!((y - y_long).norm() < 1e-9, "{} vs {}", y, y_long);
        assert!((y[0] - (3.0f64).cos()).abs() < 1e-9);
    }

    #[test]
    fn a_refusal_is_localized() {
        // y' = 1, refused beyond y = 0.5: must stop just before t = 0.5.
        let mut dp = solver(1e-9);
        let mut w = Work::default();
        let f = |_t: f64, y: &Vector2<f64>| {
            if y[0] > 0.5 {
                Err("range")
            } else {
                Ok(Vector2::new(1.0, 0.0))
            }
        };
        let stopped = dp
            .integrate(f, 0.0, Vector2::zeros(), 1.0, &mut w)
            .unwrap_err();
        assert_eq!(stopped.reason, StopReason::Refused("range"));
        assert!(stopped.t <= 0.5 && stopped.t > 0.5 - 1e-6, "{}", stopped.t);
        assert!(stopped.y[0] <= 0.5);
    }

    #[test]
    fn the_step_budget_stops_absurd_requests() {
        let mut dp = solver(1e-9);
        dp.max_steps = 100;
        let mut w = Work::default();
        let stopped = dp
            .integrate(oscillator(1.0), 0.0, Vector2::new(1.0, 0.0), 1e9, &mut w)
            .unwrap_err();
        assert_eq!(stopped.reason, StopReason::TooManySteps(100));
        assert!(stopped.t > 0.0 && stopped.y.iter().all(|v| v.is_finite()));
    }
}
