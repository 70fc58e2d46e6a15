//! The normalized motion laws s(τ) of a move and their first two derivatives (table in the
//! [module documentation](super)).

use std::f64::consts::PI;

use crate::physics::PhysicsError;

/// Default blend fraction b of the `linear` shape (fraction of the segment spent accelerating, and
/// again decelerating).
pub const DEFAULT_LINEAR_BLEND: f64 = 0.1;

/// Normalized motion law s(τ) of a move, τ ∈ [0, 1], s(0) = 0, s(1) = 1, s'(0) = s'(1) = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Constant-velocity (triangle) move with parabolic blends over the first and last fraction
    /// `blend` ∈ (0, 0.5] of the segment.
    Linear { blend: f64 },
    /// s = (1 − cos πτ)/2.
    Harmonic,
    /// s = τ − sin(2πτ)/(2π).
    Cycloidal,
    /// s = 10τ³ − 15τ⁴ + 6τ⁵.
    Poly345,
}

impl Shape {
    /// The default-blend linear shape.
    pub const LINEAR: Shape = Shape::Linear {
        blend: DEFAULT_LINEAR_BLEND,
    };

    /// Checks the blend fraction of `Linear` (must lie in (0, 0.5]).
    pub fn validate(&self) -> Result<(), PhysicsError> {
        match *self {
            Shape::Linear { blend } if !(blend > 0.0 && blend <= 0.5) => {
                Err(PhysicsError::Invalid {
                    what: "blend",
                    value: blend,
                })
            }
            _ => Ok(()),
        }
    }

    /// `(s, ds/dτ, d²s/dτ²)` at `tau` (clamped to [0, 1]).
    pub fn eval(&self, tau: f64) -> (f64, f64, f64) {
        let t = tau.clamp(0.0, 1.0);
        match *self {
            Shape::Linear { blend: b } => {
                let v = 1.0 / (1.0 - b);
                let a = v / b;
                if t < b {
                    (0.5 * a * t * t, a * t, a)
                } else if t <= 1.0 - b {
                    (0.5 * a * b * b + v * (t - b), v, 0.0)
                } else {
                    let u = 1.0 - t;
                    (1.0 - 0.5 * a * u * u, a * u, -a)
                }
            }
            Shape::Harmonic => {
                let (s, c) = (PI * t).sin_cos();
                (0.5 * (1.0 - c), 0.5 * PI * s, 0.5 * PI * PI * c)
            }
            Shape::Cycloidal => {
                let (s, c) = (2.0 * PI * t).sin_cos();
                (t - s / (2.0 * PI), 1.0 - c, 2.0 * PI * s)
            }
            Shape::Poly345 => {
                let u = 1.0 - t;
                (
                    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t),
                    30.0 * t * t * u * u,
                    60.0 * t * u * (1.0 - 2.0 * t),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL_SHAPES: [Shape; 5] = [
        Shape::LINEAR,
        Shape::Linear { blend: 0.5 },
        Shape::Harmonic,
        Shape::Cycloidal,
        Shape::Poly345,
    ];

    #[test]
    fn shapes_are_normalized_and_monotone() {
        for shape in ALL_SHAPES {
            let (s0, v0, _) = shape.eval(0.0);
            let (s1, v1, _) = shape.eval(1.0);
            assert!(s0.abs() < 1e-15 && (s1 - 1.0).abs() < 1e-15, "{shape:?}");
            assert!(v0.abs() < 1e-15 && v1.abs() < 1e-12, "{shape:?}");
            let mut last = 0.0;
            for i in 1..=1000 {
                let (s, v, a) = shape.eval(i as f64 / 1000.0);
                assert!(s >= last - 1e-15 && v >= -1e-12 && a.is_finite());
                last = s;
            }
        }
    }

    #[test]
    fn shape_derivatives_match_finite_differences() {
        for shape in ALL_SHAPES {
            let d = 1e-6;
            for i in 1..200 {
                let t = i as f64 / 200.0 + 1.234e-4; // avoid the blend corners exactly
                let (_, v, a) = shape.eval(t);
                let (sp, vp, _) = shape.eval(t + d);
                let (sm, vm, _) = shape.eval(t - d);
                assert!(
                    ((sp - sm) / (2.0 * d) - v).abs() < 1e-6,
                    "{shape:?} s' at {t}"
                );
                let corner = matches!(shape, Shape::Linear { blend } if (t - blend).abs() < 2.0 * d || (t - 1.0 + blend).abs() < 2.0 * d);
                if !corner {
                    assert!(
                        ((vp - vm) / (2.0 * d) - a).abs() < 1e-4,
                        "{shape:?} s'' at {t}"
                    );
                }
            }
        }
    }
}
