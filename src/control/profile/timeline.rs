//! The timeline of a profile: segments one after the other from t = 0, their validation, θ(t),
//! ω(t) and α(t) at any time, and the shuttle reference through the slider–crank.

use std::f64::consts::PI;

use super::{G, Profile, Reference, Shape};
use crate::physics::PhysicsError;
use crate::physics::slider_crank::SliderCrank;

/// The shortest segment \[s\]: 1 ps, a thousandth of the shortest step anyone couples these FMUs
/// with. Below it a move's ω and α (which grow as 1/T and 1/T²) can overflow to infinity.
pub const MIN_DURATION: f64 = 1e-12;

/// One instruction for building a [`Profile`] programmatically.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Move from the current angle to `to` \[rad\] in `duration` \[s\] with `shape`.
    Move {
        to: f64,
        duration: f64,
        shape: Shape,
    },
    /// Stay at the current angle for `duration` \[s\].
    Hold { duration: f64 },
}

/// One segment of a built profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start time \[s\].
    pub t_start: f64,
    /// Duration T \[s\], > 0.
    pub duration: f64,
    /// Crank angle at the start \[rad\].
    pub theta_start: f64,
    /// Crank angle at the end \[rad\] (equal to `theta_start` for a hold).
    pub theta_end: f64,
    /// Motion law; `None` for a hold.
    pub shape: Option<Shape>,
}

impl Segment {
    /// `(θ \[rad\], ω [rad/s], α [rad/s²])` at time `t` \[s\] (clamped into the segment).
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        match self.shape {
            None => (self.theta_start, 0.0, 0.0),
            Some(shape) => {
                let (s, ds, dds) = shape.eval((t - self.t_start) / self.duration);
                let d = self.theta_end - self.theta_start;
                let inv_t = 1.0 / self.duration;
                (
                    self.theta_start + d * s,
                    d * ds * inv_t,
                    d * dds * inv_t * inv_t,
                )
            }
        }
    }
}

/// Whether `theta` \[rad\] lies strictly between the dead centres, inside (0, π).
pub(super) fn inside_crank_range(theta: f64) -> bool {
    theta.is_finite() && theta > 0.0 && theta < PI
}

impl Profile {
    /// Builds a profile from θ0 \[rad\] and steps.
    ///
    /// Errors: `OutOfRange { what: "theta0" | "theta" }` for an angle not strictly inside (0, π),
    /// `Invalid { what: "duration" }` for a duration shorter than [`MIN_DURATION`] or not
    /// finite (or a non-finite total), `Invalid { what: "blend" }` for a bad linear blend.
    pub fn new(theta0: f64, steps: &[Step]) -> Result<Self, PhysicsError> {
        check_angle("theta0", theta0)?;
        let mut profile = Profile {
            theta0,
            segments: Vec::with_capacity(steps.len()),
            duration: 0.0,
        };
        for step in steps {
            profile.push(*step)?;
        }
        Ok(profile)
    }

    /// Appends one step (validated as in [`new`](Self::new)).
    pub fn push(&mut self, step: Step) -> Result<(), PhysicsError> {
        let (duration, theta_end, shape) = match step {
            Step::Move {
                to,
                duration,
                shape,
            } => {
                check_angle("theta", to)?;
                shape.validate()?;
                (duration, to, Some(shape))
            }
            Step::Hold { duration } => (duration, self.theta_end(), None),
        };
        if !(duration.is_finite() && duration >= MIN_DURATION) {
            return Err(PhysicsError::Invalid {
                what: "duration",
                value: duration,
            });
        }
        let total = self.duration + duration;
        if !total.is_finite() {
            return Err(PhysicsError::Invalid {
                what: "duration",
                value: total,
            });
        }
        self.segments.push(Segment {
            t_start: self.duration,
            duration,
            theta_start: self.theta_end(),
            theta_end,
            shape,
        });
        self.duration = total;
        Ok(())
    }

    /// Initial crank angle θ0 \[rad\].
    pub fn theta0(&self) -> f64 {
        self.theta0
    }

    /// Total duration \[s\] (0 for a profile without segments).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The segments, in time order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Crank angle at the end of the profile \[rad\].
    pub fn theta_end(&self) -> f64 {
        self.segments.last().map_or(self.theta0, |s| s.theta_end)
    }

    /// Smallest and largest crank angle reached \[rad\] (moves are monotone, so the segment ends bound them).
    pub fn theta_bounds(&self) -> (f64, f64) {
        self.segments
            .iter()
            .fold((self.theta0, self.theta0), |(lo, hi), s| {
                (lo.min(s.theta_end), hi.max(s.theta_end))
            })
    }

    /// `(θ \[rad\], ω [rad/s], α [rad/s²])` at time `t` \[s\]: θ0 at rest for t ≤ 0, the last angle at
    /// rest after the end; NaN for a NaN `t`. O(log n) in the number of segments.
    pub fn theta(&self, t: f64) -> (f64, f64, f64) {
        if t.is_nan() {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        if t <= 0.0 {
            return (self.theta0, 0.0, 0.0);
        }
        if t >= self.duration {
            return (self.theta_end(), 0.0, 0.0);
        }
        let i = self
            .segments
            .partition_point(|s| s.t_start <= t)
            .saturating_sub(1);
        match self.segments.get(i) {
            Some(seg) => seg.eval(t),
            None => (self.theta_end(), 0.0, 0.0),
        }
    }

    /// Shuttle reference at time `t` \[s\] through the exact slider–crank `crank`
    /// (x = X_c(crank.theta0) − X_c(θ); normally crank.theta0 equals this profile's θ0):
    /// x_ref = x(θ), v_ref = x'(θ) ω, a_ref = x''(θ) ω² + x'(θ) α.
    pub fn reference(&self, crank: &SliderCrank, t: f64) -> Reference {
        let (theta, omega, alpha) = self.theta(t);
        let (x, dx, ddx) = crank.x_of_theta(theta);
        Reference {
            x,
            v: dx * omega,
            a: ddx * omega * omega + dx * alpha,
            theta,
        }
    }
}

fn check_angle(what: &'static str, theta: f64) -> Result<(), PhysicsError> {
    if !theta.is_finite() {
        return Err(PhysicsError::Invalid { what, value: theta });
    }
    if theta <= 0.0 {
        return Err(PhysicsError::OutOfRange {
            what,
            value: theta,
            limit: 0.0,
        });
    }
    if theta >= PI {
        return Err(PhysicsError::OutOfRange {
            what,
            value: theta,
            limit: PI,
        });
    }
    Ok(())
}

/// Why [`Profile::push`] refused a step, in the words of [`PhysicsError`]'s own message but with
/// every number printed by [`G`] (`theta = 4`, not `theta = 4e0`).
pub(super) fn describe(e: &PhysicsError) -> String {
    match *e {
        PhysicsError::OutOfRange { what, value, limit } => format!(
            "{what} = {} is outside the model's valid range (bound {})",
            G(value),
            G(limit)
        ),
        PhysicsError::Invalid { what, value } => {
            format!("{what} = {} is not a valid value", G(value))
        }
        PhysicsError::Breaks {
            what,
            value,
            rule,
            limit,
        } => format!(
            "{what} = {} breaks the rule {rule} (bound {})",
            G(value),
            G(limit)
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{DEG, crank1, crank2};
    use super::*;

    #[test]
    fn boundary_values() {
        let p = Profile::parse(
            "rise 10us to 60deg; dwell 5us; rise 10us by 20deg harmonic",
            30.0 * DEG,
        )
        .unwrap();
        assert_eq!(p.theta(-1.0), (30.0 * DEG, 0.0, 0.0));
        assert_eq!(p.theta(0.0), (30.0 * DEG, 0.0, 0.0));
        assert!((p.duration() - 25e-6).abs() < 1e-18);
        let (th, w, a) = p.theta(1.0);
        assert!((th - 80.0 * DEG).abs() < 1e-12 && w == 0.0 && a == 0.0);
        let (th, w, _) = p.theta(12e-6);
        assert!((th - 60.0 * DEG).abs() < 1e-12 && w == 0.0);
        assert!(p.theta(f64::NAN).0.is_nan());
        assert_eq!(p.theta(f64::NEG_INFINITY).0, 30.0 * DEG);
        assert!((p.theta(f64::INFINITY).0 - 80.0 * DEG).abs() < 1e-12);
        let empty = Profile::new(1.0, &[]).unwrap();
        assert_eq!(empty.theta(1e-6), (1.0, 0.0, 0.0));
        assert_eq!(empty.duration(), 0.0);
    }

    /// Every time at which α may jump (joints and linear blend corners).
    fn breaks(p: &Profile) -> Vec<f64> {
        let mut b = Vec::new();
        for s in p.segments() {
            b.push(s.t_start);
            if let Some(Shape::Linear { blend }) = s.shape {
                b.push(s.t_start + blend * s.duration);
                b.push(s.t_start + (1.0 - blend) * s.duration);
            }
        }
        b.push(p.duration());
        b
    }

    #[test]
    fn continuity_at_joints() {
        for p in [
            Profile::parse("case1", 30.0 * DEG).unwrap(),
            Profile::parse("case2", 30.0 * DEG).unwrap(),
        ] {
            let eps = 1e-13;
            for tb in breaks(&p) {
                let (t1, w1, a1) = p.theta(tb - eps);
                let (t2, w2, a2) = p.theta(tb + eps);
                // |Δθ| ≤ |ω|·2ε ≈ 1e6·2e-13.
                assert!((t1 - t2).abs() < 1e-6, "θ jump at {tb}");
                // |Δω| ≤ |α|·2ε ≈ 1e11·2e-13.
                assert!((w1 - w2).abs() < 0.1, "ω jump at {tb}: {w1} {w2}");
                assert!(a1.is_finite() && a2.is_finite());
            }
            // Exactly: each segment ends where and as (at rest) the next begins.
            for pair in p.segments().windows(2) {
                let (a, b) = (pair[0], pair[1]);
                assert_eq!(a.t_start + a.duration, b.t_start);
                let (ta, wa, _) = a.eval(b.t_start);
                let (tb, wb, _) = b.eval(b.t_start);
                assert!((ta - tb).abs() < 1e-15 && wa.abs() < 1e-6 && wb.abs() < 1e-6);
            }
            for i in 0..=100_000 {
                let (th, w, a) = p.theta(p.duration() * i as f64 / 100_000.0);
                assert!(th.is_finite() && w.is_finite() && a.is_finite());
                assert!(th > 0.0 && th < PI);
            }
        }
    }

    #[test]
    fn omega_and_alpha_match_finite_differences() {
        let text = "rise 10us to 60deg linear(0.2); dwell 3us; rise 7us by 30deg harmonic; \
                    fall 9us to 50deg cycloidal; return 11us poly345; dwell 1us";
        let p = Profile::parse(text, 30.0 * DEG).unwrap();
        let br = breaks(&p);
        let d = 1e-10;
        for i in 0..=4000 {
            let t = -2e-6 + (p.duration() + 4e-6) * i as f64 / 4000.0;
            let (_, w, a) = p.theta(t);
            let (tp, wp, _) = p.theta(t + d);
            let (tm, wm, _) = p.theta(t - d);
            assert!(((tp - tm) / (2.0 * d) - w).abs() < 1e-3 * 1e5, "ω at {t}");
            if br.iter().all(|&b| (t - b).abs() > 2.0 * d) {
                assert!(((wp - wm) / (2.0 * d) - a).abs() < 1e-5 * 1e11, "α at {t}");
            }
        }
    }

    #[test]
    fn reference_is_the_chain_rule_of_x_theta() {
        for (p, crank) in [
            (Profile::parse("case1", 30.0 * DEG).unwrap(), crank1()),
            (Profile::parse("case2", 30.0 * DEG).unwrap(), crank2()),
        ] {
            let br = breaks(&p);
            let d = 1e-10;
            let x_of_t = |t: f64| crank.x_of_theta(p.theta(t).0).0;
            let mut v_max: f64 = 0.0;
            let mut a_max: f64 = 0.0;
            for i in 0..=3000 {
                let t = p.duration() * i as f64 / 3000.0;
                let r = p.reference(&crank, t);
                v_max = v_max.max(r.v.abs());
                a_max = a_max.max(r.a.abs());
            }
            for i in 0..=3000 {
                let t = p.duration() * (i as f64 + 0.37) / 3000.0;
                let r = p.reference(&crank, t);
                assert!((r.x - x_of_t(t)).abs() < 1e-20);
                assert_eq!(r.theta, p.theta(t).0);
                let fd_v = (x_of_t(t + d) - x_of_t(t - d)) / (2.0 * d);
                assert!(
                    (fd_v - r.v).abs() < 1e-5 * v_max,
                    "v at {t}: {fd_v} vs {}",
                    r.v
                );
                if br.iter().all(|&b| (t - b).abs() > 2.0 * d) {
                    let fd_a =
                        (p.reference(&crank, t + d).v - p.reference(&crank, t - d).v) / (2.0 * d);
                    assert!(
                        (fd_a - r.a).abs() < 1e-5 * a_max,
                        "a at {t}: {fd_a} vs {}",
                        r.a
                    );
                }
            }
        }
    }

    #[test]
    fn programmatic_builder_validates() {
        assert!(Profile::new(0.0, &[]).is_err());
        assert!(Profile::new(1.0, &[Step::Hold { duration: 0.0 }]).is_err());
        assert!(Profile::new(1.0, &[Step::Hold { duration: f64::NAN }]).is_err());
        let mv = |to, shape| Step::Move {
            to,
            duration: 1e-6,
            shape,
        };
        assert!(Profile::new(1.0, &[mv(PI, Shape::Harmonic)]).is_err());
        assert!(Profile::new(1.0, &[mv(2.0, Shape::Linear { blend: 0.0 })]).is_err());
        assert!(Profile::new(1.0, &[mv(2.0, Shape::Linear { blend: f64::NAN })]).is_err());
        let p = Profile::new(
            1.0,
            &[mv(2.0, Shape::Poly345), Step::Hold { duration: 1e-6 }],
        )
        .unwrap();
        assert_eq!(p.segments()[1].t_start, 1e-6);
        assert_eq!(p.theta(1.5e-6).0, 2.0);
    }

    #[test]
    fn refusals_are_described_in_g_style() {
        let mut p = Profile::new(1.0, &[]).unwrap();
        let e = p
            .push(Step::Move {
                to: 4.0,
                duration: 1e-6,
                shape: Shape::Harmonic,
            })
            .unwrap_err();
        assert_eq!(
            describe(&e),
            "theta = 4 is outside the model's valid range (bound 3.141592653589793)"
        );
        let e = p.push(Step::Hold { duration: 2.5e-13 }).unwrap_err();
        assert_eq!(describe(&e), "duration = 2.5e-13 is not a valid value");
        p.push(Step::Hold { duration: 1e308 }).unwrap();
        let e = p.push(Step::Hold { duration: 1e308 }).unwrap_err();
        assert_eq!(describe(&e), "duration = inf is not a valid value");
        let e = PhysicsError::Breaks {
            what: "Ki",
            value: 1e20,
            rule: "Ki < Kp·Kd",
            limit: 123456.5,
        };
        assert_eq!(
            describe(&e),
            "Ki = 1e20 breaks the rule Ki < Kp·Kd (bound 123456.5)"
        );
    }
}
