//! Exact kinematics of the slider–crank that turns the shuttle's translation into a crank rotation
//! (paper Eq. 19–20, Fig. 13).
//!
//! The crank (length `r` \[m\]) turns about a fixed pivot; the coupler (length `l` \[m\]) joins the crank pin
//! to the slider pin on the shuttle's line of motion, which passes through the crank pivot. The crank
//! angle θ \[rad\] is measured from top dead centre (crank and coupler in line, slider farthest from the
//! pivot), so the pivot-to-slider distance is
//!
//! ```text
//! X_c(θ) = r cos θ + √(l² − r² sin² θ)          [m]
//! ```
//!
//! with dead centres at θ = 0 (X_c = l + r) and θ = π (X_c = l − r); the crank works in [0, π].
//! The shuttle displacement is measured from the reference crank angle θ0:
//! `x(θ) = X_c(θ0) − X_c(θ)`, so x = 0 at θ0 and x grows with θ on (0, π).
//!
//! The inverse uses the law of cosines in the triangle (r, l, X_c) (paper Eq. 20) and takes the angle
//! with `atan2`; the sine comes from Heron's formula, which keeps full precision near the dead centres.

use crate::physics::PhysicsError;

/// Slider–crank geometry: crank `r` \[m\], coupler `l` \[m\] (l > r), reference crank angle `theta0` \[rad\]
/// at which the shuttle displacement is zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SliderCrank {
    /// Crank length r \[m\], > 0.
    pub r: f64,
    /// Coupler length l \[m\], > r.
    pub l: f64,
    /// Reference crank angle θ0 \[rad\] in [0, π], where x = 0.
    pub theta0: f64,
    /// X_c(θ0) [m], the pivot-to-slider distance at x = 0 (kept: every evaluation needs it).
    x_c0: f64,
}

impl SliderCrank {
    /// Checked constructor: `r` > 0, `l` > `r` (both finite) and `theta0` in [0, π].
    ///
    /// Errors: `Invalid` for non-finite or non-positive lengths / non-finite θ0, `OutOfRange` for
    /// l ≤ r (limit r) or θ0 outside [0, π] (limit 0 or π).
    pub fn new(r: f64, l: f64, theta0: f64) -> Result<Self, PhysicsError> {
        if !(r.is_finite() && r > 0.0) {
            return Err(PhysicsError::Invalid {
                what: "r",
                value: r,
            });
        }
        if !(l.is_finite() && l > 0.0) {
            return Err(PhysicsError::Invalid {
                what: "l",
                value: l,
            });
        }
        if l <= r {
            return Err(PhysicsError::Breaks {
                what: "r",
                value: r,
                rule: "r < l (the crank shorter than the coupler)",
                limit: l,
            });
        }
        if !theta0.is_finite() {
            return Err(PhysicsError::Invalid {
                what: "theta0",
                value: theta0,
            });
        }
        if theta0 < 0.0 {
            return Err(PhysicsError::OutOfRange {
                what: "theta0",
                value: theta0,
                limit: 0.0,
            });
        }
        if theta0 > std::f64::consts::PI {
            return Err(PhysicsError::OutOfRange {
                what: "theta0",
                value: theta0,
                limit: std::f64::consts::PI,
            });
        }
        let mut crank = Self {
            r,
            l,
            theta0,
            x_c0: 0.0,
        };
        crank.x_c0 = crank.x_c(theta0);
        Ok(crank)
    }

    /// Pivot-to-slider distance X_c(θ) = r cos θ + √(l² − r² sin² θ) \[m\] at crank angle `theta` \[rad\].
    pub fn x_c(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.r * c + self.root(s)
    }

    /// √(l² − r² sin² θ) \[m\], written as a product so that it never takes the root of a negative.
    fn root(&self, sin_theta: f64) -> f64 {
        let rs = self.r * sin_theta;
        ((self.l - rs) * (self.l + rs)).sqrt()
    }

    /// Shuttle displacement and its crank-angle derivatives at crank angle `theta` \[rad\]:
    /// `(x \[m\], dx/dθ [m/rad], d²x/dθ² [m/rad²])`, with x = X_c(θ0) − X_c(θ).
    ///
    /// Valid for every finite θ (the formula is 2π-periodic); a NaN angle gives NaN values.
    /// With S = √(l² − r² sin² θ):
    /// `dx/dθ = r sin θ (1 + r cos θ / S)`,
    /// `d²x/dθ² = r cos θ + r² cos 2θ / S + r⁴ sin² θ cos² θ / S³`.
    pub fn x_of_theta(&self, theta: f64) -> (f64, f64, f64) {
        let r = self.r;
        let (s, c) = theta.sin_cos();
        let root = self.root(s);
        let x = self.x_c0 - (r * c + root);
        let dx = r * s * (1.0 + r * c / root);
        let sc = s * c;
        let ddx = r * c + r * r * (c * c - s * s) / root + r.powi(4) * sc * sc / root.powi(3);
        (x, dx, ddx)
    }

    /// Reachable shuttle stroke `(x_min, x_max)` \[m\]: x at θ = 0 (X_c = l + r) and at θ = π
    /// (X_c = l − r). x_min ≤ 0 ≤ x_max.
    pub fn x_range(&self) -> (f64, f64) {
        (self.x_c0 - (self.l + self.r), self.x_c0 - (self.l - self.r))
    }

    /// Crank angle θ \[rad\] in [0, π] that puts the shuttle at displacement `x` \[m\] (inverse of
    /// [`x_of_theta`](Self::x_of_theta) on [0, π]).
    ///
    /// cos θ = (r² + X_c² − l²) / (2 X_c r) (paper Eq. 20) and 2 X_c r sin θ = 4·area of the
    /// triangle (r, l, X_c) by Heron's formula; θ = atan2 of the two. Values within 1e-12 relative
    /// (of l + r) beyond either end of the stroke are clamped to the dead centre.
    ///
    /// Errors: `Invalid` if `x` is not finite; `OutOfRange` (limit = the stroke end it passes) if `x`
    /// lies outside [`x_range`](Self::x_range).
    pub fn theta_of_x(&self, x: f64) -> Result<f64, PhysicsError> {
        if !x.is_finite() {
            return Err(PhysicsError::Invalid {
                what: "x",
                value: x,
            });
        }
        let (r, l) = (self.r, self.l);
        let (x_min, x_max) = self.x_range();
        let tol = 1e-12 * (l + r);
        let mut xc = self.x_c0 - x;
        if xc > l + r {
            if xc - (l + r) > tol {
                return Err(PhysicsError::OutOfRange {
                    what: "x",
                    value: x,
                    limit: x_min,
                });
            }
            xc = l + r;
        }
        if xc < l - r {
            if (l - r) - xc > tol {
                return Err(PhysicsError::OutOfRange {
                    what: "x",
                    value: x,
                    limit: x_max,
                });
            }
            xc = l - r;
        }
        // 16·area² = (r + X + l)(−r + X + l)(r − X + l)(r + X − l); each factor ≥ 0 on the stroke.
        let heron = (r + xc + l) * (xc + l - r) * (r + l - xc).max(0.0) * (r + xc - l).max(0.0);
        let sin_part = heron.sqrt(); // = 2 X_c r sin θ
        let cos_part = (r - l) * (r + l) + xc * xc; // = 2 X_c r cos θ
        Ok(sin_part.atan2(cos_part))
    }

    /// Crank angle θ(x) [rad] (as [`theta_of_x`](Self::theta_of_x)) and its slope dθ/dx
    /// [rad/m] = 1 / (dx/dθ) at that angle, for `x` strictly inside the stroke. At a dead
    /// centre dx/dθ = 0 and the slope is unbounded: `OutOfRange` with the stroke end as limit.
    pub fn theta_and_slope(&self, x: f64) -> Result<(f64, f64), PhysicsError> {
        let theta = self.theta_of_x(x)?;
        let (_, dx_dtheta, _) = self.x_of_theta(theta);
        let slope = 1.0 / dx_dtheta;
        let dead_centre = theta == 0.0 || theta == std::f64::consts::PI;
        if !dead_centre && dx_dtheta > 0.0 && slope.is_finite() {
            Ok((theta, slope))
        } else {
            let (x_min, x_max) = self.x_range();
            let limit = if theta < 0.5 * std::f64::consts::PI {
                x_min
            } else {
                x_max
            };
            Err(PhysicsError::OutOfRange {
                what: "x",
                value: x,
                limit,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn case1() -> SliderCrank {
        SliderCrank::new(40e-6, 160e-6, PI / 6.0).unwrap()
    }

    fn case2() -> SliderCrank {
        SliderCrank::new(100e-6, 400e-6, PI / 6.0).unwrap()
    }

    #[test]
    fn zero_at_theta0_and_monotone() {
        for sc in [case1(), case2()] {
            let (x, dx, _) = sc.x_of_theta(sc.theta0);
            assert!(x.abs() < 1e-20);
            assert!(dx > 0.0);
            let mut last = f64::NEG_INFINITY;
            for i in 1..1000 {
                let th = PI * i as f64 / 1000.0;
                let (x, dx, _) = sc.x_of_theta(th);
                assert!(x > last && dx > 0.0);
                last = x;
            }
        }
    }

    #[test]
    fn theta_slope_matches_finite_differences() {
        for sc in [case1(), case2()] {
            let (x_min, x_max) = sc.x_range();
            for i in 1..200 {
                // away from the dead centres, where the slope is unbounded
                let x = x_min + (x_max - x_min) * (0.02 + 0.96 * i as f64 / 200.0);
                let (theta, slope) = sc.theta_and_slope(x).unwrap();
                assert_eq!(theta.to_bits(), sc.theta_of_x(x).unwrap().to_bits());
                let h = 1e-6 * (x_max - x_min);
                let f = |d: f64| sc.theta_of_x(x + d * h).unwrap();
                let fd = (8.0 * (f(1.0) - f(-1.0)) - (f(2.0) - f(-2.0))) / (12.0 * h);
                assert!(
                    (slope - fd).abs() <= 1e-7 * slope.abs(),
                    "x={x}: {slope} vs {fd}"
                );
            }
            // at the dead centres: refused, naming the stroke end
            for end in [x_min, x_max] {
                match sc.theta_and_slope(end) {
                    Err(PhysicsError::OutOfRange {
                        what: "x", limit, ..
                    }) => {
                        assert_eq!(limit, end)
                    }
                    other => panic!("{other:?}"),
                }
            }
            assert!(sc.theta_and_slope(x_max + 1e-6).is_err());
        }
    }

    #[test]
    fn round_trip() {
        for sc in [case1(), case2()] {
            for i in 0..=2000 {
                let th = PI * i as f64 / 2000.0;
                let (x, _, _) = sc.x_of_theta(th);
                let back = sc.theta_of_x(x).unwrap();
                // Near dead centres dθ/dx is unbounded: compare in x there, in θ elsewhere.
                let (x2, _, _) = sc.x_of_theta(back);
                assert!((x2 - x).abs() < 1e-18, "x round trip at θ = {th}");
                if th > 1e-3 && th < PI - 1e-3 {
                    assert!((back - th).abs() < 1e-10, "θ round trip {th} -> {back}");
                }
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for sc in [case1(), case2()] {
            for i in 0..=200 {
                let th = -1.0 + 5.0 * i as f64 / 200.0;
                let d = 1e-5;
                let (_, dx, ddx) = sc.x_of_theta(th);
                let (xp, dxp, _) = sc.x_of_theta(th + d);
                let (xm, dxm, _) = sc.x_of_theta(th - d);
                let fd1 = (xp - xm) / (2.0 * d);
                let fd2 = (dxp - dxm) / (2.0 * d);
                assert!(
                    (fd1 - dx).abs() < 1e-9 * sc.r,
                    "dx/dθ at {th}: {fd1} vs {dx}"
                );
                assert!(
                    (fd2 - ddx).abs() < 1e-9 * sc.r,
                    "d²x/dθ² at {th}: {fd2} vs {ddx}"
                );
            }
        }
    }

    #[test]
    fn dead_centres() {
        for sc in [case1(), case2()] {
            let (x_min, x_max) = sc.x_range();
            assert!(x_min < 0.0 && x_max > 0.0);
            assert!((x_max - x_min - 2.0 * sc.r).abs() < 1e-18);
            assert_eq!(sc.theta_of_x(x_min).unwrap(), 0.0);
            assert!((sc.theta_of_x(x_max).unwrap() - PI).abs() < 1e-15);
            let (x0, dx0, _) = sc.x_of_theta(0.0);
            let (xpi, dxpi, _) = sc.x_of_theta(PI);
            assert!((x0 - x_min).abs() < 1e-18 && (xpi - x_max).abs() < 1e-18);
            assert!(dx0.abs() < 1e-18 && dxpi.abs() < 1e-18);
            // Within 1e-12 relative: clamped, not refused.
            let eps = 1e-13 * (sc.l + sc.r);
            assert_eq!(sc.theta_of_x(x_min - eps).unwrap(), 0.0);
            assert!((sc.theta_of_x(x_max + eps).unwrap() - PI).abs() < 1e-15);
        }
    }

    #[test]
    fn refuses_outside_stroke_and_nan() {
        let sc = case1();
        let (x_min, x_max) = sc.x_range();
        let span = x_max - x_min;
        match sc.theta_of_x(x_max + 1e-9 * span) {
            Err(PhysicsError::OutOfRange {
                what: "x", limit, ..
            }) => assert_eq!(limit, x_max),
            other => panic!("{other:?}"),
        }
        match sc.theta_of_x(x_min - 1e-9 * span) {
            Err(PhysicsError::OutOfRange {
                what: "x", limit, ..
            }) => assert_eq!(limit, x_min),
            other => panic!("{other:?}"),
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                sc.theta_of_x(bad),
                Err(PhysicsError::Invalid { what: "x", .. })
            ));
        }
        let (x, dx, ddx) = sc.x_of_theta(f64::NAN);
        assert!(x.is_nan() && dx.is_nan() && ddx.is_nan());
    }

    #[test]
    fn constructor_validates() {
        assert!(SliderCrank::new(0.0, 1.0, 0.5).is_err());
        assert!(SliderCrank::new(-1.0, 1.0, 0.5).is_err());
        assert!(SliderCrank::new(f64::NAN, 1.0, 0.5).is_err());
        assert!(SliderCrank::new(1.0, f64::INFINITY, 0.5).is_err());
        assert!(matches!(
            SliderCrank::new(1.0, 1.0, 0.5),
            Err(PhysicsError::Breaks { what: "r", .. })
        ));
        assert!(SliderCrank::new(1.0, 2.0, -0.1).is_err());
        assert!(SliderCrank::new(1.0, 2.0, 3.2).is_err());
        assert!(SliderCrank::new(1.0, 2.0, f64::NAN).is_err());
        assert!(SliderCrank::new(1.0, 2.0, 0.0).is_ok());
        assert!(SliderCrank::new(1.0, 2.0, PI).is_ok());
    }
}
