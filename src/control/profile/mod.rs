//! Crank-angle dwell-motion profiles θ(t) and the shuttle reference they imply.
//!
//! A [`Profile`] starts at rest at the crank angle θ0 \[rad\] at t = 0 s and is a sequence of segments:
//! *moves* ("go to angle A in duration T with shape S") and *holds* ("stay for T"). Rise, fall and
//! return are moves; dwell is a hold. Before t = 0 the crank rests at θ0; after the last segment it
//! rests at the last angle. Every move starts and ends at rest, so θ and ω = dθ/dt are continuous at
//! every joint and α = d²θ/dt² is finite everywhere (it may jump at joints for `harmonic` and at the
//! blend corners of `linear`). All angles must lie strictly inside (0, π), between the dead centres.
//!
//! # Shapes
//! With τ = (t − t_start)/T ∈ [0, 1] and θ = θ_start + (θ_end − θ_start)·s(τ):
//!
//! | shape | s(τ) | peak \|s'\| | peak \|s''\| |
//! |---|---|---|---|
//! | `linear(b)` (alias `triangle`) | constant velocity with parabolic blends over the first and last fraction b of the segment | 1/(1−b) | 1/(b(1−b)) |
//! | `harmonic` (alias `sine`) | (1 − cos πτ)/2 | π/2 | π²/2 |
//! | `cycloidal` (alias `cycloid`) | τ − sin(2πτ)/(2π) | 2 | 2π |
//! | `poly345` | 10τ³ − 15τ⁴ + 6τ⁵ | 15/8 | 10/√3 |
//!
//! `linear` is the paper's triangle (constant-speed rise). A pure linear rise has velocity jumps no
//! controller can follow, so its corners are blended: over τ ∈ [0, b] the crank accelerates uniformly
//! (s'' = 1/(b(1−b))), cruises at s' = 1/(1−b), and decelerates uniformly over τ ∈ [1−b, 1]; it still
//! reaches the target exactly at τ = 1. b ∈ (0, 0.5] ("fraction of the segment spent in each blend");
//! the default is [`DEFAULT_LINEAR_BLEND`] = 0.1 (b = 0.5 is a bang–bang parabola).
//!
//! # Grammar
//! ```text
//! profile   := preset | statement (sep statement)*        (empty statements are allowed)
//! preset    := "case1" | "case2"                            (the whole text; see below)
//! sep       := ";" | newline                                ("#" starts a comment to end of line)
//! statement := ("rise" | "fall" | "move") duration ("to" | "by") angle [shape]
//!            | "return" duration [shape]                    (moves back to θ0)
//!            | ("dwell" | "hold") duration
//! duration  := number unit,   unit ∈ s | ms | us | µs | ns   (at least 1 ps: MIN_DURATION)
//! angle     := number unit,   unit ∈ deg | ° | rad
//!              "to A" is absolute, "by A" is relative to the current angle (may be negative)
//! shape     := "linear" ["(" blend ")"] | "triangle" ["(" blend ")"]
//!            | "harmonic" | "sine" | "cycloidal" | "cycloid" | "poly345"
//!              (default when omitted: cycloidal; blend ∈ (0, 0.5], default 0.1)
//! number    := decimal with optional sign, fraction and exponent: 10, 2.5, -20, 1e-5
//! ```
//! Keywords (statement words, `to`, `by`, shape names), units and preset names are lowercase and
//! case-sensitive, as SI units are (`ms` is a millisecond, `Ms` would be a megasecond); a word that
//! differs from one of them only in case is refused with its right spelling. The exponent of a
//! number may be written `e` or `E`. Whitespace between a number and its unit is optional.
//! Examples (θ0 = 30°):
//! ```text
//! rise 10us to 60deg cycloidal; dwell 10us; return 10us harmonic
//! rise 10us to 60deg linear(0.2); dwell 5us; rise 5us by 10deg poly345; dwell 5us; return 15us
//! move 2e-5 s to 1.5 rad   # newlines separate statements too
//! hold 10 µs
//! ```
//! Malformed text gives a [`ProfileError`] naming the offending token and its byte offset, e.g.
//! `profile: unexpected token 'foo' at position 5: expected a duration such as 10us`, or for
//! `RISE 10us to 60deg`:
//! `profile: unknown keyword 'RISE' at position 0: keywords are lowercase (did you mean 'rise'?)`
//! (likewise `unknown unit 'Ms'` and `unknown preset 'CASE1'`). Numbers in the messages are
//! printed like `%g`, with the shortest digits that read back exactly: `1e308`, `2.5e-13`, `190`.
//!
//! # Presets
//! Designed for θ0 = 30° (`Profile::parse(name, θ0)` uses the θ0 it is given as the start).
//! - `case1` (r = 40 µm, l = 160 µm): [`CASE1`] — three identical-amplitude dwells at θ* = 88.9328…°
//!   where x(θ*) = 37.72 µm (the paper's Case I peak), rises and returns of 10 µs with shapes
//!   linear (blended triangle), harmonic and cycloidal, 10 µs dwells; 120 µs in all.
//! - `case2` (r = 100 µm, l = 400 µm): [`CASE2`] — three dwells at x = 60, 120 and 179.5 µm
//!   (θ = 69.74°, 104.25°, 161.36°; the last is the paper's Case II peak, 18.6° from bottom dead
//!   centre), poly345 rises and returns of 10, 15 and 20 µs, 10 µs dwells; 150 µs in all.
//!
//! # Shuttle reference
//! [`Profile::reference`] maps θ(t) through the exact slider–crank
//! ([`SliderCrank`](crate::physics::slider_crank::SliderCrank)):
//! x_ref = x(θ), v_ref = x'(θ) ω, a_ref = x''(θ) ω² + x'(θ) α.

// shapes: the normalized motion laws s(τ); timeline: segments, their validation and evaluation over
// time, the shuttle reference; grammar: the text form, its presets and ProfileError.
mod grammar;
mod shapes;
mod timeline;

pub use grammar::{CASE1, CASE2, ProfileError, ProfileErrorKind};
pub use shapes::{DEFAULT_LINEAR_BLEND, Shape};
pub use timeline::{MIN_DURATION, Segment, Step};

use std::fmt;

/// A crank-angle profile: θ0 at t = 0, then consecutive segments.
///
/// Built from steps ([`Profile::new`], [`Profile::push`]) or from text ([`Profile::parse`]);
/// evaluated with [`Profile::theta`] and [`Profile::reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    theta0: f64,
    segments: Vec<Segment>,
    duration: f64,
}

/// Shuttle reference at one instant: position `x` \[m\], velocity `v` [m/s], acceleration `a` [m/s²],
/// and the crank angle `theta` \[rad\] it comes from.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Reference {
    /// x_ref \[m\].
    pub x: f64,
    /// v_ref [m/s].
    pub v: f64,
    /// a_ref [m/s²].
    pub a: f64,
    /// θ_ref \[rad\].
    pub theta: f64,
}

impl Reference {
    /// Constant-acceleration extrapolation by `tau` \[s\] (for an external reference known only at t_k):
    /// x + v τ + a τ²/2, v + a τ, a; `theta` is carried over unchanged.
    pub fn extrapolate(&self, tau: f64) -> Reference {
        Reference {
            x: self.x + self.v * tau + 0.5 * self.a * tau * tau,
            v: self.v + self.a * tau,
            a: self.a,
            theta: self.theta,
        }
    }
}

/// A number as the profile's messages print it, in the style of C's `%g` but with the shortest
/// digits that read back to the same `f64`: fixed notation (`60`, `0.001`, `190.00000000000003`)
/// unless the decimal exponent is below −4 or at least max(6, number of digits), then exponent
/// notation without a `+` or leading zeros (`1e308`, `2.5e-13`, `1e6`); `inf`, `-inf`, `NaN`.
#[derive(Debug, Clone, Copy)]
struct G(f64);

impl fmt::Display for G {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if !x.is_finite() {
            return write!(f, "{x}");
        }
        // `{:e}` and `{}` both print the shortest round-trip digits; `{:e}` also shows the exponent.
        let sci = format!("{x:e}");
        let (mantissa, exponent) = sci.split_once('e').unwrap_or((&sci, "0"));
        let exponent: i32 = exponent.parse().unwrap_or(0);
        let digits = mantissa.bytes().filter(u8::is_ascii_digit).count() as i32;
        if exponent < -4 || exponent >= digits.max(6) {
            f.write_str(&sci)
        } else {
            write!(f, "{x}")
        }
    }
}

/// Values shared by the tests of the submodules.
#[cfg(test)]
mod fixtures {
    use crate::physics::slider_crank::SliderCrank;
    use std::f64::consts::PI;

    pub(super) const DEG: f64 = PI / 180.0;

    /// Case I crank: r = 40 µm, l = 160 µm, θ0 = 30°.
    pub(super) fn crank1() -> SliderCrank {
        SliderCrank::new(40e-6, 160e-6, 30.0 * DEG).unwrap()
    }

    /// Case II crank: r = 100 µm, l = 400 µm, θ0 = 30°.
    pub(super) fn crank2() -> SliderCrank {
        SliderCrank::new(100e-6, 400e-6, 30.0 * DEG).unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extrapolation() {
        let r = Reference {
            x: 1.0,
            v: 2.0,
            a: 4.0,
            theta: 0.5,
        };
        let e = r.extrapolate(0.5);
        assert_eq!((e.x, e.v, e.a, e.theta), (1.0 + 1.0 + 0.5, 4.0, 4.0, 0.5));
    }

    #[test]
    fn numbers_print_in_g_style() {
        let cases = [
            (0.0, "0"),
            (-0.0, "-0"),
            (60.0, "60"),
            (-29.999999999999996, "-29.999999999999996"),
            (0.5, "0.5"),
            (1e-4, "0.0001"),
            (1.5e-5, "1.5e-5"),
            (2.5e-13, "2.5e-13"),
            (100000.0, "100000"),
            (1e6, "1e6"),
            (1234567.0, "1234567"),
            (1.23e7, "1.23e7"),
            (1e308, "1e308"),
            (-1.7976931348623157e308, "-1.7976931348623157e308"),
            (5e-324, "5e-324"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "NaN"),
        ];
        for (x, want) in cases {
            assert_eq!(G(x).to_string(), want, "{x:e}");
            if x.is_finite() {
                assert_eq!(want.parse::<f64>().unwrap().to_bits(), x.to_bits());
            }
        }
    }
}
