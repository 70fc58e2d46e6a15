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
//! Keywords and units are case-insensitive; whitespace between a number and its unit is optional.
//! Examples (θ0 = 30°):
//! ```text
//! rise 10us to 60deg cycloidal; dwell 10us; return 10us harmonic
//! rise 10us to 60deg linear(0.2); dwell 5us; rise 5us by 10deg poly345; dwell 5us; return 15us
//! move 2e-5 s to 1.5 rad   # newlines separate statements too
//! hold 10 µs
//! ```
//! Malformed text gives a [`ProfileError`] naming the offending token and its byte offset, e.g.
//! `profile: unexpected token 'foo' at position 5: expected a duration such as 10us`.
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
//! [`Profile::reference`] maps θ(t) through the exact slider–crank ([`SliderCrank`]):
//! x_ref = x(θ), v_ref = x'(θ) ω, a_ref = x''(θ) ω² + x'(θ) α.

use std::f64::consts::PI;
use std::fmt;

use crate::physics::PhysicsError;
use crate::physics::slider_crank::SliderCrank;

/// Default blend fraction b of the `linear` shape (fraction of the segment spent accelerating, and
/// again decelerating).
pub const DEFAULT_LINEAR_BLEND: f64 = 0.1;

/// The shortest segment \[s\]: 1 ps, a thousandth of the shortest step anyone couples these FMUs
/// with. Below it a move's ω and α (which grow as 1/T and 1/T²) can overflow to infinity.
pub const MIN_DURATION: f64 = 1e-12;

/// Case I preset (r = 40 µm, l = 160 µm, θ0 = 30°): peak x = 37.72 µm at 88.93284768475533°.
pub const CASE1: &str = "dwell 5us; \
rise 10us to 88.93284768475533deg linear; dwell 10us; return 10us linear; dwell 10us; \
rise 10us to 88.93284768475533deg harmonic; dwell 10us; return 10us harmonic; dwell 10us; \
rise 10us to 88.93284768475533deg cycloidal; dwell 10us; return 10us cycloidal; dwell 5us";

/// Case II preset (r = 100 µm, l = 400 µm, θ0 = 30°): dwells at x = 60, 120, 179.5 µm.
pub const CASE2: &str = "dwell 5us; \
rise 10us to 69.743439002384deg poly345; dwell 10us; return 10us poly345; dwell 10us; \
rise 15us to 104.24950269450339deg poly345; dwell 10us; return 15us poly345; dwell 10us; \
rise 20us to 161.36281906346528deg poly345; dwell 10us; return 20us poly345; dwell 5us";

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

/// A crank-angle profile: θ0 at t = 0, then consecutive segments.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    theta0: f64,
    segments: Vec<Segment>,
    duration: f64,
}

/// Why a profile text could not be parsed: the offending `token` (empty at the end of the text),
/// its byte offset `position` in the text, and what was expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProfileError {
    /// The offending token as written (empty at end of text).
    pub token: String,
    /// Byte offset of the token in the text.
    pub position: usize,
    /// What was wrong / expected.
    pub message: String,
}

impl fmt::Display for ProfileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.token.is_empty() {
            write!(
                f,
                "profile: unexpected end of text at position {}: {}",
                self.position, self.message
            )
        } else {
            write!(
                f,
                "profile: unexpected token '{}' at position {}: {}",
                self.token, self.position, self.message
            )
        }
    }
}

impl std::error::Error for ProfileError {}

fn inside_crank_range(theta: f64) -> bool {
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

    /// The grammar text a preset name stands for (`case1`, `case2`; case-insensitive), if any.
    pub fn preset(name: &str) -> Option<&'static str> {
        let name = name.trim();
        if name.eq_ignore_ascii_case("case1") {
            Some(CASE1)
        } else if name.eq_ignore_ascii_case("case2") {
            Some(CASE2)
        } else {
            None
        }
    }

    /// Parses a preset name or a profile in the grammar of the module documentation, starting at
    /// `theta0` \[rad\] (must lie strictly inside (0, π)). Never panics.
    pub fn parse(text: &str, theta0: f64) -> Result<Self, ProfileError> {
        if !inside_crank_range(theta0) {
            return Err(ProfileError {
                token: format!("theta0 = {theta0} rad"),
                position: 0,
                message: "the initial crank angle must lie strictly inside (0, π) rad".into(),
            });
        }
        let text = Self::preset(text).unwrap_or(text);
        Parser::new(text, theta0).run()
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

// ---------------------------------------------------------------------------------------------
// Lexer and parser.

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Number(f64),
    Word,
    Sep,
    Open,
    Close,
    Other,
}

#[derive(Debug, Clone, Copy)]
struct Token<'a> {
    kind: Kind,
    text: &'a str,
    pos: usize,
}

fn is_word_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_' || c == '°' || c == 'µ' || c == 'μ'
}

/// Splits `text` into tokens; never fails (unknown characters become `Other` tokens).
fn lex(text: &str) -> Vec<Token<'_>> {
    let bytes = text.as_bytes();
    let digit_at = |i: usize| bytes.get(i).is_some_and(|b| b.is_ascii_digit());
    let mut tokens = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some((pos, c)) = chars.next() {
        let mut end = pos + c.len_utf8();
        let kind = if c == '\n' || c == ';' {
            Kind::Sep
        } else if c.is_whitespace() {
            continue;
        } else if c == '#' {
            while chars.next_if(|&(_, c)| c != '\n').is_some() {}
            continue;
        } else if c == '(' {
            Kind::Open
        } else if c == ')' {
            Kind::Close
        } else if c.is_ascii_digit()
            || (c == '.' && digit_at(pos + 1))
            || ((c == '+' || c == '-')
                && (digit_at(pos + 1) || (bytes.get(pos + 1) == Some(&b'.') && digit_at(pos + 2))))
        {
            // Digits, an optional fraction, an optional exponent (only if a digit follows it).
            let mut i = pos + 1;
            while digit_at(i) {
                i += 1;
            }
            if bytes.get(i) == Some(&b'.') {
                i += 1;
                while digit_at(i) {
                    i += 1;
                }
            }
            if matches!(bytes.get(i), Some(b'e' | b'E')) {
                let j = if matches!(bytes.get(i + 1), Some(b'+' | b'-')) {
                    i + 2
                } else {
                    i + 1
                };
                if digit_at(j) {
                    i = j;
                    while digit_at(i) {
                        i += 1;
                    }
                }
            }
            end = i;
            while chars.next_if(|&(p, _)| p < end).is_some() {}
            match text.get(pos..end).and_then(|s| s.parse::<f64>().ok()) {
                Some(value) => Kind::Number(value),
                None => Kind::Other,
            }
        } else if is_word_char(c) {
            while let Some((p, c)) = chars.next_if(|&(_, c)| is_word_char(c)) {
                end = p + c.len_utf8();
            }
            Kind::Word
        } else {
            Kind::Other
        };
        tokens.push(Token {
            kind,
            text: text.get(pos..end).unwrap_or(""),
            pos,
        });
    }
    tokens
}

const EXPECT_STATEMENT: &str = "expected a statement: rise|fall|move <duration> to|by <angle> [shape], \
return <duration> [shape], dwell|hold <duration>, or a preset name (case1, case2)";
const EXPECT_DURATION: &str = "expected a duration such as 10us";
const EXPECT_TIME_UNIT: &str =
    "expected a time unit (s, ms, us, µs, ns) after the number, as in 10us";
const EXPECT_ANGLE: &str = "expected an angle such as 60deg or 1.05rad";
const EXPECT_ANGLE_UNIT: &str =
    "expected an angle unit (deg, °, rad) after the number, as in 60deg";
const EXPECT_TO_BY: &str = "expected 'to <angle>' or 'by <angle>'";
const EXPECT_END: &str = "expected ';', a newline or the end of the text";
const SHAPES: &str =
    "linear, linear(<blend>), triangle, harmonic, sine, cycloidal, cycloid, poly345";

struct Parser<'a> {
    text: &'a str,
    tokens: Vec<Token<'a>>,
    next: usize,
    profile: Profile,
}

impl<'a> Parser<'a> {
    fn new(text: &'a str, theta0: f64) -> Self {
        Parser {
            text,
            tokens: lex(text),
            next: 0,
            profile: Profile {
                theta0,
                segments: Vec::new(),
                duration: 0.0,
            },
        }
    }

    fn peek(&self) -> Option<Token<'a>> {
        self.tokens.get(self.next).copied()
    }

    fn bump(&mut self) -> Option<Token<'a>> {
        let t = self.peek();
        if t.is_some() {
            self.next += 1;
        }
        t
    }

    /// Error at `token` (or at the end of the text when `None`).
    fn error(&self, token: Option<Token<'_>>, message: impl Into<String>) -> ProfileError {
        match token {
            Some(t) => ProfileError {
                token: t.text.to_string(),
                position: t.pos,
                message: message.into(),
            },
            None => ProfileError {
                token: String::new(),
                position: self.text.len(),
                message: message.into(),
            },
        }
    }

    /// Error spanning from `first` to the end of `last` (e.g. a number and its unit).
    fn error_span(
        &self,
        first: Token<'_>,
        last: Token<'_>,
        message: impl Into<String>,
    ) -> ProfileError {
        let end = last.pos + last.text.len();
        ProfileError {
            token: self
                .text
                .get(first.pos..end)
                .unwrap_or(first.text)
                .to_string(),
            position: first.pos,
            message: message.into(),
        }
    }

    fn run(mut self) -> Result<Profile, ProfileError> {
        let mut statements = 0usize;
        loop {
            match self.peek() {
                None => break,
                Some(t) if t.kind == Kind::Sep => {
                    self.next += 1;
                }
                Some(_) => {
                    self.statement()?;
                    statements += 1;
                    match self.bump() {
                        None => break,
                        Some(t) if t.kind == Kind::Sep => {}
                        other => return Err(self.error(other, EXPECT_END)),
                    }
                }
            }
        }
        if statements == 0 {
            return Err(self.error(None, EXPECT_STATEMENT));
        }
        Ok(self.profile)
    }

    fn statement(&mut self) -> Result<(), ProfileError> {
        let head = self.bump();
        let keyword = match head {
            Some(t) if t.kind == Kind::Word => t.text.to_lowercase(),
            _ => return Err(self.error(head, EXPECT_STATEMENT)),
        };
        match keyword.as_str() {
            "rise" | "fall" | "move" => {
                let duration = self.duration()?;
                let dir = self.bump();
                let relative = match dir {
                    Some(t) if t.kind == Kind::Word && t.text.eq_ignore_ascii_case("to") => false,
                    Some(t) if t.kind == Kind::Word && t.text.eq_ignore_ascii_case("by") => true,
                    _ => return Err(self.error(dir, EXPECT_TO_BY)),
                };
                let (value, first, last) = self.angle()?;
                let to = if relative {
                    self.profile.theta_end() + value
                } else {
                    value
                };
                if !inside_crank_range(to) {
                    return Err(self.error_span(
                        first,
                        last,
                        format!(
                            "the target crank angle {:.6}° is outside (0°, 180°): crank angles must stay \
                             strictly between the dead centres",
                            to.to_degrees()
                        ),
                    ));
                }
                let shape = self.shape()?;
                self.push(
                    head,
                    Step::Move {
                        to,
                        duration,
                        shape,
                    },
                )
            }
            "return" => {
                let duration = self.duration()?;
                let shape = self.shape()?;
                let to = self.profile.theta0;
                self.push(
                    head,
                    Step::Move {
                        to,
                        duration,
                        shape,
                    },
                )
            }
            "dwell" | "hold" => {
                let duration = self.duration()?;
                self.push(head, Step::Hold { duration })
            }
            _ => Err(self.error(head, EXPECT_STATEMENT)),
        }
    }

    fn push(&mut self, head: Option<Token<'_>>, step: Step) -> Result<(), ProfileError> {
        self.profile
            .push(step)
            .map_err(|e| self.error(head, format!("cannot add this segment: {e}")))
    }

    /// A number followed by a unit word; returns (number, number token, unit token).
    fn quantity(
        &mut self,
        expect: &str,
        expect_unit: &str,
    ) -> Result<(f64, Token<'a>, Token<'a>), ProfileError> {
        let num = self.bump();
        let (value, num_tok) = match num {
            Some(t) => match t.kind {
                Kind::Number(v) => (v, t),
                _ => return Err(self.error(num, expect)),
            },
            None => return Err(self.error(None, expect)),
        };
        let unit = self.bump();
        match unit {
            Some(u) if u.kind == Kind::Word => Ok((value, num_tok, u)),
            _ => Err(self.error(unit, expect_unit)),
        }
    }

    fn duration(&mut self) -> Result<f64, ProfileError> {
        let (value, first, unit) = self.quantity(EXPECT_DURATION, EXPECT_TIME_UNIT)?;
        let scale = match unit.text.to_lowercase().as_str() {
            "s" => 1.0,
            "ms" => 1e-3,
            "us" | "µs" | "μs" => 1e-6,
            "ns" => 1e-9,
            _ => return Err(self.error(Some(unit), EXPECT_TIME_UNIT)),
        };
        let seconds = value * scale;
        if !(seconds.is_finite() && seconds >= MIN_DURATION) {
            return Err(self.error_span(
                first,
                unit,
                "a duration must be finite and at least 1 ps",
            ));
        }
        Ok(seconds)
    }

    fn angle(&mut self) -> Result<(f64, Token<'a>, Token<'a>), ProfileError> {
        let (value, first, unit) = self.quantity(EXPECT_ANGLE, EXPECT_ANGLE_UNIT)?;
        let rad = match unit.text.to_lowercase().as_str() {
            "deg" | "°" => value.to_radians(),
            "rad" => value,
            _ => return Err(self.error(Some(unit), EXPECT_ANGLE_UNIT)),
        };
        Ok((rad, first, unit))
    }

    /// Optional shape; cycloidal when the statement ends here.
    fn shape(&mut self) -> Result<Shape, ProfileError> {
        let tok = match self.peek() {
            None => return Ok(Shape::Cycloidal),
            Some(t) if t.kind == Kind::Sep => return Ok(Shape::Cycloidal),
            Some(t) => t,
        };
        if tok.kind != Kind::Word {
            return Err(self.error(Some(tok), format!("expected a shape ({SHAPES}) or ';'")));
        }
        self.next += 1;
        match tok.text.to_lowercase().as_str() {
            "linear" | "triangle" => {
                if self.peek().is_some_and(|t| t.kind == Kind::Open) {
                    self.next += 1;
                    let num = self.bump();
                    let blend = match num {
                        Some(t) => match t.kind {
                            Kind::Number(b) if b > 0.0 && b <= 0.5 => b,
                            Kind::Number(_) => {
                                return Err(self
                                    .error(num, "the linear blend fraction must lie in (0, 0.5]"));
                            }
                            _ => {
                                return Err(
                                    self.error(num, "expected a blend fraction such as 0.1")
                                );
                            }
                        },
                        None => {
                            return Err(self.error(None, "expected a blend fraction such as 0.1"));
                        }
                    };
                    let close = self.bump();
                    if !close.is_some_and(|t| t.kind == Kind::Close) {
                        return Err(self.error(close, "expected ')'"));
                    }
                    Ok(Shape::Linear { blend })
                } else {
                    Ok(Shape::LINEAR)
                }
            }
            "harmonic" | "sine" => Ok(Shape::Harmonic),
            "cycloidal" | "cycloid" => Ok(Shape::Cycloidal),
            "poly345" => Ok(Shape::Poly345),
            _ => Err(self.error(Some(tok), format!("expected a shape ({SHAPES}) or ';'"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = PI / 180.0;

    fn crank1() -> SliderCrank {
        SliderCrank::new(40e-6, 160e-6, 30.0 * DEG).unwrap()
    }

    fn crank2() -> SliderCrank {
        SliderCrank::new(100e-6, 400e-6, 30.0 * DEG).unwrap()
    }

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

    #[test]
    fn presets_hit_the_papers_peak_deflections() {
        let x_peak = |crank: &SliderCrank, p: &Profile| crank.x_of_theta(p.theta_bounds().1).0;
        let p1 = Profile::parse("case1", 30.0 * DEG).unwrap();
        let x1 = x_peak(&crank1(), &p1);
        assert!((x1 / 37.72e-6 - 1.0).abs() < 1e-9, "case1 peak {x1}");
        assert!((p1.duration() - 120e-6).abs() < 1e-15);
        let p2 = Profile::parse("CASE2", 30.0 * DEG).unwrap();
        let x2 = x_peak(&crank2(), &p2);
        assert!((x2 / 179.5e-6 - 1.0).abs() < 1e-9, "case2 peak {x2}");
        assert!((p2.duration() - 150e-6).abs() < 1e-15);
        // The three case2 dwells sit at 60, 120 and 179.5 µm.
        let dwells: Vec<f64> = p2
            .segments()
            .iter()
            .filter(|s| s.shape.is_none() && s.theta_start > 31.0 * DEG)
            .map(|s| crank2().x_of_theta(s.theta_start).0)
            .collect();
        assert_eq!(dwells.len(), 3);
        for (x, want) in dwells.iter().zip([60e-6, 120e-6, 179.5e-6]) {
            assert!((x / want - 1.0).abs() < 1e-9);
        }
        // Both stay at least 15° away from the dead centres.
        for p in [&p1, &p2] {
            let (lo, hi) = p.theta_bounds();
            assert!(lo >= 15.0 * DEG && hi <= 165.0 * DEG);
        }
        // Case1: three rises of the same amplitude with three different shapes.
        let rises: Vec<&Segment> = p1
            .segments()
            .iter()
            .filter(|s| s.theta_end > s.theta_start)
            .collect();
        assert_eq!(rises.len(), 3);
        assert!(rises.iter().all(|s| s.theta_end == rises[0].theta_end));
        assert!(rises[0].shape != rises[1].shape && rises[1].shape != rises[2].shape);
    }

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
    fn grammar_accepts_documented_forms() {
        let th0 = 30.0 * DEG;
        let p = Profile::parse(
            "  RISE 10 us TO 60 DEG Linear(0.25) ;; Dwell 1e1us\n# comment ; ignored\nreturn 0.01ms sine;\n\
             move 2e-5 s to 1.5 rad; hold 10 µs; fall 10μs by -10° triangle; rise 1000ns to 100deg cycloid;",
            th0,
        )
        .unwrap();
        let s = p.segments();
        assert_eq!(s.len(), 7);
        assert_eq!(s[0].shape, Some(Shape::Linear { blend: 0.25 }));
        assert!((s[0].theta_end - 60.0 * DEG).abs() < 1e-15);
        assert!((s[1].duration - 10e-6).abs() < 1e-18 && s[1].shape.is_none());
        assert_eq!(s[2].theta_end, th0);
        assert_eq!(s[2].shape, Some(Shape::Harmonic));
        assert!((s[3].duration - 2e-5).abs() < 1e-18 && s[3].theta_end == 1.5);
        assert_eq!(s[3].shape, Some(Shape::Cycloidal));
        assert!((s[5].theta_end - (1.5 - 10.0 * DEG)).abs() < 1e-15);
        assert_eq!(s[5].shape, Some(Shape::LINEAR));
        assert!((s[6].duration - 1e-6).abs() < 1e-18);
        // Preset name with surrounding whitespace.
        assert_eq!(
            Profile::parse(" case1\n", th0).unwrap(),
            Profile::parse(CASE1, th0).unwrap()
        );
    }

    fn err(text: &str) -> ProfileError {
        match Profile::parse(text, 30.0 * DEG) {
            Err(e) => e,
            Ok(p) => panic!("accepted {text:?}: {p:?}"),
        }
    }

    #[test]
    fn grammar_errors_name_token_and_position() {
        let e = err("rise foo to 60deg");
        assert_eq!((e.token.as_str(), e.position), ("foo", 5));
        assert_eq!(
            e.to_string(),
            "profile: unexpected token 'foo' at position 5: expected a duration such as 10us"
        );
        let e = err("dwell 10us; rise 10us to 60deg; jump 3us");
        assert_eq!((e.token.as_str(), e.position), ("jump", 32));
        let e = err("rise 10 parsecs to 60deg");
        assert_eq!((e.token.as_str(), e.position), ("parsecs", 8));
        let e = err("rise 10us to 190deg");
        assert_eq!((e.token.as_str(), e.position), ("190deg", 13));
        let e = err("rise 10us to 0deg");
        assert_eq!(e.token, "0deg");
        let e = err("rise 10us by -30deg");
        assert_eq!(e.token, "-30deg");
        let e = err("rise 10us to 60");
        assert_eq!((e.token.as_str(), e.position), ("", 15));
        assert!(
            e.to_string()
                .starts_with("profile: unexpected end of text at position 15")
        );
        let e = err("rise 10us to 60deg wobbly");
        assert_eq!((e.token.as_str(), e.position), ("wobbly", 19));
        let e = err("rise 10us to 60deg linear(0.7)");
        assert_eq!((e.token.as_str(), e.position), ("0.7", 26));
        let e = err("rise 10us to 60deg linear(0.2");
        assert_eq!(e.token, "");
        let e = err("dwell -5us");
        assert_eq!((e.token.as_str(), e.position), ("-5us", 6));
        let e = err("dwell 0us");
        assert_eq!(e.token, "0us");
        let e = err("dwell 1e400s");
        assert_eq!(e.token, "1e400s");
        // shorter than 1 ps (the fuzzer found a move in 2e-211 s: its α overflowed to -inf)
        let e = err("rise 2222222222e-220ms to 30.5deg");
        assert_eq!((e.token.as_str(), e.position), ("2222222222e-220ms", 5));
        assert!(e.message.contains("at least 1 ps"), "{e}");
        let e = err("dwell 0.999ps");
        assert_eq!(e.token, "ps");
        let e = err("rise 0.00099999ns to 60deg");
        assert_eq!(e.token, "0.00099999ns");
        // the shortest, steepest move allowed still has finite rates
        let p = Profile::parse("rise 0.001ns to 179.9deg linear(0.001)", 1e-3).unwrap();
        for t in [0.0, 1e-15, 5e-13, 1e-12] {
            let (theta, omega, alpha) = p.theta(t);
            assert!(theta.is_finite() && omega.is_finite() && alpha.is_finite());
        }
        let e = err("dwell 10us 5us");
        assert_eq!((e.token.as_str(), e.position), ("5", 11));
        let e = err("rise 10us at 60deg");
        assert_eq!(e.token, "at");
        let e = err("dwell 10us; ¿qué?");
        assert_eq!((e.token.as_str(), e.position), ("¿", 12));
        let e = err("");
        assert_eq!((e.token.as_str(), e.position), ("", 0));
        let e = err(" ;\n; # only a comment");
        assert_eq!(e.token, "");
        let e = err("case3");
        assert_eq!(e.token, "case3");
        let e = Profile::parse("dwell 1us", 0.0).unwrap_err();
        assert!(e.message.contains("initial crank angle"));
        assert!(Profile::parse("dwell 1us", f64::NAN).is_err());
        assert!(Profile::parse("dwell 1us", PI).is_err());
    }

    /// xorshift64* pseudo-random numbers for the fuzz tests.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }
    }

    fn check_error_is_well_formed(text: &str, e: &ProfileError) {
        assert!(e.position <= text.len(), "{text:?}: {e:?}");
        assert!(text.is_char_boundary(e.position), "{text:?}: {e:?}");
        if e.token.is_empty() {
            assert_eq!(e.position, text.len(), "{text:?}: {e:?}");
        } else {
            assert!(text[e.position..].starts_with(&e.token), "{text:?}: {e:?}");
        }
        assert!(!e.to_string().is_empty());
    }

    #[test]
    fn fuzz_random_strings_never_panic() {
        let pieces = [
            "rise",
            "fall",
            "move",
            "return",
            "dwell",
            "hold",
            "to",
            "by",
            "10",
            "1.5",
            "-20",
            "1e-5",
            "0",
            "+.5",
            "9e999",
            "us",
            "µs",
            "μs",
            "ms",
            "ns",
            "s",
            "deg",
            "rad",
            "°",
            ";",
            "\n",
            " ",
            "(",
            ")",
            "linear",
            "triangle",
            "harmonic",
            "sine",
            "cycloidal",
            "poly345",
            "0.2",
            "#",
            "case1",
            "case2",
            "é",
            "日本",
            "🦀",
            "\u{0301}",
            "\0",
            "\t",
            ".",
            "-",
            "+",
            "e",
            "E",
            "1e",
            "5.",
            "..",
            "--1",
        ];
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut accepted = 0;
        for _ in 0..20_000 {
            let mut text = String::new();
            for _ in 0..rng.below(14) {
                if rng.below(5) == 0 {
                    // Any Unicode scalar value.
                    let c = char::from_u32((rng.next() % 0x11_0000) as u32).unwrap_or('\u{FFFD}');
                    text.push(c);
                } else {
                    text.push_str(pieces[rng.below(pieces.len())]);
                    if rng.below(2) == 0 {
                        text.push(' ');
                    }
                }
            }
            match Profile::parse(&text, 0.5) {
                Ok(p) => {
                    accepted += 1;
                    let (lo, hi) = p.theta_bounds();
                    assert!(lo > 0.0 && hi < PI && p.duration().is_finite());
                    let _ = p.theta(p.duration() * 0.5);
                }
                Err(e) => check_error_is_well_formed(&text, &e),
            }
        }
        assert!(accepted > 0);
    }

    #[test]
    fn fuzz_grammar_like_statements() {
        let heads = ["rise", "fall", "move", "return", "dwell", "hold"];
        let nums = ["10", "2.5", "-3", "0", "1e-6", "7e2"];
        let tunits = ["us", "ns", "ms", "s", "µs", "deg"];
        let aunits = ["deg", "rad", "°", "us"];
        let shapes = [
            "",
            "linear",
            "linear(0.3)",
            "linear(0)",
            "harmonic",
            "cycloidal",
            "poly345",
            "sine",
        ];
        let mut rng = Rng(12345);
        let mut ok = 0;
        for _ in 0..20_000 {
            let mut text = String::new();
            for _ in 0..1 + rng.below(5) {
                text.push_str(heads[rng.below(heads.len())]);
                text.push(' ');
                text.push_str(nums[rng.below(nums.len())]);
                text.push_str(tunits[rng.below(tunits.len())]);
                if rng.below(3) > 0 {
                    text.push_str([" to ", " by "][rng.below(2)]);
                    text.push_str(nums[rng.below(nums.len())]);
                    text.push_str(aunits[rng.below(aunits.len())]);
                }
                text.push(' ');
                text.push_str(shapes[rng.below(shapes.len())]);
                text.push_str([";", "\n", "; ", ""][rng.below(4)]);
            }
            match Profile::parse(&text, 1.0) {
                Ok(p) => {
                    ok += 1;
                    for s in p.segments() {
                        assert!(s.theta_end > 0.0 && s.theta_end < PI && s.duration > 0.0);
                    }
                }
                Err(e) => check_error_is_well_formed(&text, &e),
            }
        }
        assert!(ok > 100, "only {ok} accepted");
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
}
