//! The text form of a profile (grammar in the [module documentation](super)): the presets, a
//! lexer that never fails, a recursive-descent parser over its tokens, and [`ProfileError`].

use std::fmt;

use super::timeline::{describe, inside_crank_range};
use super::{G, MIN_DURATION, Profile, Shape, Step};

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

/// The preset names and the texts they stand for.
const PRESETS: [(&str, &str); 2] = [("case1", CASE1), ("case2", CASE2)];

/// The words the grammar knows, by the place they may appear in; all lowercase.
const STATEMENT_WORDS: [&str; 6] = ["rise", "fall", "move", "return", "dwell", "hold"];
const DIRECTION_WORDS: [&str; 2] = ["to", "by"];
const SHAPE_WORDS: [&str; 7] = [
    "linear",
    "triangle",
    "harmonic",
    "sine",
    "cycloidal",
    "cycloid",
    "poly345",
];
const TIME_UNITS: [&str; 6] = ["s", "ms", "us", "µs", "μs", "ns"];
const ANGLE_UNITS: [&str; 3] = ["deg", "°", "rad"];

/// What kind of mistake a [`ProfileError`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProfileErrorKind {
    /// The token (or the end of the text) is not what the grammar allows there.
    Unexpected,
    /// A keyword or shape name written in another case, such as `RISE` or `Harmonic`.
    KeywordCase,
    /// A unit written in another case, such as `US` or `Ms` (units are case-sensitive, as in SI).
    UnitCase,
    /// A preset name written in another case, such as `CASE1`.
    PresetCase,
}

/// Why a profile text could not be parsed: the offending `token` (empty at the end of the text),
/// its byte offset `position` in the text, what kind of mistake it is, and what was expected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProfileError {
    /// The offending token as written (empty at end of text).
    pub token: String,
    /// Byte offset of the token in the text.
    pub position: usize,
    /// What kind of mistake: an unexpected token, or a known word in the wrong case.
    pub kind: ProfileErrorKind,
    /// What was wrong / expected; for a word in the wrong case, its right spelling.
    pub message: String,
}

impl fmt::Display for ProfileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.kind {
            ProfileErrorKind::Unexpected if self.token.is_empty() => {
                return write!(
                    f,
                    "profile: unexpected end of text at position {}: {}",
                    self.position, self.message
                );
            }
            ProfileErrorKind::Unexpected => "unexpected token",
            ProfileErrorKind::KeywordCase => "unknown keyword",
            ProfileErrorKind::UnitCase => "unknown unit",
            ProfileErrorKind::PresetCase => "unknown preset",
        };
        write!(
            f,
            "profile: {what} '{}' at position {}: {}",
            self.token, self.position, self.message
        )
    }
}

/// The word among `words` (all lowercase) that `text` spells in another case, if any.
fn in_other_case(text: &str, words: &[&'static str]) -> Option<&'static str> {
    let lower = text.to_lowercase();
    words.iter().copied().find(|&w| w != text && w == lower)
}

/// The error for `token` at `position`, a known word of the class `kind` that should be spelled
/// `right`.
fn wrong_case(token: &str, position: usize, kind: ProfileErrorKind, right: &str) -> ProfileError {
    let words = match kind {
        ProfileErrorKind::UnitCase => "units",
        ProfileErrorKind::PresetCase => "preset names",
        ProfileErrorKind::KeywordCase | ProfileErrorKind::Unexpected => "keywords",
    };
    ProfileError {
        token: token.to_string(),
        position,
        kind,
        message: format!("{words} are lowercase (did you mean '{right}'?)"),
    }
}

impl std::error::Error for ProfileError {}

impl Profile {
    /// The grammar text a preset name stands for (`case1`, `case2`, exactly, with any whitespace
    /// around it), if any.
    pub fn preset(name: &str) -> Option<&'static str> {
        let name = name.trim();
        PRESETS
            .iter()
            .find(|&&(preset, _)| preset == name)
            .map(|&(_, text)| text)
    }

    /// Parses a preset name or a profile in the grammar of the module documentation, starting at
    /// `theta0` \[rad\] (must lie strictly inside (0, π)). Never panics.
    pub fn parse(text: &str, theta0: f64) -> Result<Self, ProfileError> {
        if !inside_crank_range(theta0) {
            return Err(ProfileError {
                token: format!("theta0 = {} rad", G(theta0)),
                position: 0,
                kind: ProfileErrorKind::Unexpected,
                message: "the initial crank angle must lie strictly inside (0, π) rad".into(),
            });
        }
        if let Some(preset) = Self::preset(text) {
            return Parser::new(preset, theta0).run();
        }
        let name = text.trim();
        if let Some(right) = in_other_case(name, &PRESETS.map(|(preset, _)| preset)) {
            let position = text.len() - text.trim_start().len();
            return Err(wrong_case(
                name,
                position,
                ProfileErrorKind::PresetCase,
                right,
            ));
        }
        Parser::new(text, theta0).run()
    }
}

/// What a token is. A `Word` is a run of letters, digits, `_`, `°`, `µ` and `μ` that does not
/// begin like a number.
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
                kind: ProfileErrorKind::Unexpected,
                message: message.into(),
            },
            None => ProfileError {
                token: String::new(),
                position: self.text.len(),
                kind: ProfileErrorKind::Unexpected,
                message: message.into(),
            },
        }
    }

    /// Error at the word `word`, found where one of `words` was expected: if it spells one of
    /// them in another case, the `kind` error that names the right spelling, else `message`.
    fn not_one_of(
        &self,
        word: Token<'_>,
        words: &[&'static str],
        kind: ProfileErrorKind,
        message: impl Into<String>,
    ) -> ProfileError {
        match in_other_case(word.text, words) {
            Some(right) => wrong_case(word.text, word.pos, kind, right),
            None => self.error(Some(word), message),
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
            kind: ProfileErrorKind::Unexpected,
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
            Some(t) if t.kind == Kind::Word => t,
            _ => return Err(self.error(head, EXPECT_STATEMENT)),
        };
        match keyword.text {
            "rise" | "fall" | "move" => {
                let duration = self.duration()?;
                let dir = self.bump();
                let relative = match dir {
                    Some(t) if t.kind == Kind::Word => match t.text {
                        "to" => false,
                        "by" => true,
                        _ => {
                            return Err(self.not_one_of(
                                t,
                                &DIRECTION_WORDS,
                                ProfileErrorKind::KeywordCase,
                                EXPECT_TO_BY,
                            ));
                        }
                    },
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
                            "the target crank angle {}° is outside (0°, 180°): crank angles must stay \
                             strictly between the dead centres",
                            G(to.to_degrees())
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
            _ => Err(self.not_one_of(
                keyword,
                &STATEMENT_WORDS,
                ProfileErrorKind::KeywordCase,
                EXPECT_STATEMENT,
            )),
        }
    }

    fn push(&mut self, head: Option<Token<'_>>, step: Step) -> Result<(), ProfileError> {
        self.profile
            .push(step)
            .map_err(|e| self.error(head, format!("cannot add this segment: {}", describe(&e))))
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
        let scale = match unit.text {
            "s" => 1.0,
            "ms" => 1e-3,
            "us" | "µs" | "μs" => 1e-6,
            "ns" => 1e-9,
            _ => {
                return Err(self.not_one_of(
                    unit,
                    &TIME_UNITS,
                    ProfileErrorKind::UnitCase,
                    EXPECT_TIME_UNIT,
                ));
            }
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
        let rad = match unit.text {
            "deg" | "°" => value.to_radians(),
            "rad" => value,
            _ => {
                return Err(self.not_one_of(
                    unit,
                    &ANGLE_UNITS,
                    ProfileErrorKind::UnitCase,
                    EXPECT_ANGLE_UNIT,
                ));
            }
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
        match tok.text {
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
            _ => Err(self.not_one_of(
                tok,
                &SHAPE_WORDS,
                ProfileErrorKind::KeywordCase,
                format!("expected a shape ({SHAPES}) or ';'"),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::Segment;
    use super::super::fixtures::{DEG, crank1, crank2};
    use super::*;
    use crate::physics::slider_crank::SliderCrank;
    use std::f64::consts::PI;

    #[test]
    fn presets_hit_the_papers_peak_deflections() {
        let x_peak = |crank: &SliderCrank, p: &Profile| crank.x_of_theta(p.theta_bounds().1).0;
        let p1 = Profile::parse("case1", 30.0 * DEG).unwrap();
        let x1 = x_peak(&crank1(), &p1);
        assert!((x1 / 37.72e-6 - 1.0).abs() < 1e-9, "case1 peak {x1}");
        assert!((p1.duration() - 120e-6).abs() < 1e-15);
        let p2 = Profile::parse("case2", 30.0 * DEG).unwrap();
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
    fn grammar_accepts_documented_forms() {
        let th0 = 30.0 * DEG;
        let p = Profile::parse(
            "  rise 10 us to 60 deg linear(0.25) ;; dwell 1E1us\n# comment ; ignored\nreturn 0.01ms sine;\n\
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

    /// Keywords, shape names, units and preset names are lowercase only; a word that differs from
    /// one only in case is refused, naming the word and its position and giving the right spelling.
    #[test]
    fn uppercase_keywords_are_refused_with_a_hint() {
        let e = err("RISE 10us to 60deg");
        assert_eq!((e.token.as_str(), e.position), ("RISE", 0));
        assert_eq!(
            e.to_string(),
            "profile: unknown keyword 'RISE' at position 0: keywords are lowercase (did you mean 'rise'?)"
        );
        for (text, token, position, right) in [
            ("Dwell 5us", "Dwell", 0, "dwell"),
            ("dwell 5us; HOLD 5us", "HOLD", 11, "hold"),
            ("FALL 10us to 20deg", "FALL", 0, "fall"),
            ("mOvE 10us to 20deg", "mOvE", 0, "move"),
            ("Return 5us", "Return", 0, "return"),
            ("rise 10us TO 60deg", "TO", 10, "to"),
            ("rise 10us By 10deg", "By", 10, "by"),
            ("rise 10us to 60deg Harmonic", "Harmonic", 19, "harmonic"),
            ("rise 10us to 60deg LINEAR(0.2)", "LINEAR", 19, "linear"),
            ("rise 10us to 60deg Triangle", "Triangle", 19, "triangle"),
            ("rise 10us to 60deg SINE", "SINE", 19, "sine"),
            ("rise 10us to 60deg Cycloidal", "Cycloidal", 19, "cycloidal"),
            ("rise 10us to 60deg CYCLOID", "CYCLOID", 19, "cycloid"),
            ("rise 10us to 60deg POLY345", "POLY345", 19, "poly345"),
        ] {
            let e = err(text);
            assert_eq!((e.token.as_str(), e.position), (token, position), "{text}");
            check_error_is_well_formed(text, &e);
            assert_eq!(
                e.to_string(),
                format!(
                    "profile: unknown keyword '{token}' at position {position}: \
                     keywords are lowercase (did you mean '{right}'?)"
                ),
            );
        }
        // Units are case-sensitive as in SI: Ms would be a megasecond, not a millisecond.
        for (text, token, position, right) in [
            ("dwell 1Ms", "Ms", 7, "ms"),
            ("dwell 1MS", "MS", 7, "ms"),
            ("dwell 10US", "US", 8, "us"),
            ("dwell 1e-6 S", "S", 11, "s"),
            ("dwell 10 µS", "µS", 9, "µs"),
            ("dwell 10ΜS", "ΜS", 8, "μs"),
            ("dwell 1000Ns", "Ns", 10, "ns"),
            ("rise 10us to 60DEG", "DEG", 15, "deg"),
            ("rise 10us to 1Rad", "Rad", 14, "rad"),
        ] {
            let e = err(text);
            assert_eq!((e.token.as_str(), e.position), (token, position), "{text}");
            check_error_is_well_formed(text, &e);
            assert_eq!(
                e.to_string(),
                format!(
                    "profile: unknown unit '{token}' at position {position}: \
                     units are lowercase (did you mean '{right}'?)"
                ),
            );
        }
        // Preset names: the whole text, around which whitespace is allowed.
        let e = err(" CASE2 ");
        assert_eq!((e.token.as_str(), e.position), ("CASE2", 1));
        assert_eq!(
            e.to_string(),
            "profile: unknown preset 'CASE2' at position 1: preset names are lowercase (did you mean 'case2'?)"
        );
        assert_eq!(
            err("CASE1").to_string(),
            "profile: unknown preset 'CASE1' at position 0: preset names are lowercase (did you mean 'case1'?)"
        );
        let e = err("\tCase1\n");
        assert_eq!((e.token.as_str(), e.position), ("Case1", 1));
        check_error_is_well_formed("\tCase1\n", &e);
        assert_eq!(Profile::preset("CASE1"), None);
        assert_eq!(Profile::preset("Case2"), None);
        assert_eq!(Profile::preset(" case1\n"), Some(CASE1));
        // A word that is none of them in any case, or one where another class is expected, is
        // simply unexpected.
        for text in [
            "RISEN 10us",
            "rise 10DEG to 60deg",
            "rise 10us to 60US",
            "dwell 1us; CASE1",
        ] {
            let shown = err(text).to_string();
            assert!(shown.starts_with("profile: unexpected token"), "{shown}");
        }
        // The exponent of a number is not a keyword: 1E1 is 10.
        let p = Profile::parse("dwell 1E1us", 30.0 * DEG).unwrap();
        assert!((p.duration() - 10e-6).abs() < 1e-18);
    }

    #[test]
    fn case_errors_have_their_own_kind() {
        let kind = |text: &str| err(text).kind;
        assert_eq!(
            kind("rise 10us to 60deg Poly345"),
            ProfileErrorKind::KeywordCase
        );
        assert_eq!(kind("dwell 10Us"), ProfileErrorKind::UnitCase);
        assert_eq!(kind("\tCase2\n"), ProfileErrorKind::PresetCase);
        assert_eq!(
            kind("rise 10us to 60deg wobbly"),
            ProfileErrorKind::Unexpected
        );
        assert_eq!(kind("rise 10us to"), ProfileErrorKind::Unexpected);
        let e = Profile::parse("dwell 1us", 0.0).unwrap_err();
        assert_eq!(e.kind, ProfileErrorKind::Unexpected);
    }

    /// Numbers in messages are printed like %g with the shortest digits that read back exactly:
    /// `1e308`, not 309 digits.
    #[test]
    fn huge_angles_are_reported_in_g_style() {
        let outside = |deg: &str| {
            format!(
                "the target crank angle {deg}° is outside (0°, 180°): crank angles must stay \
                 strictly between the dead centres"
            )
        };
        let e = err("rise 10us by 1e308deg");
        assert_eq!((e.token.as_str(), e.position), ("1e308deg", 13));
        assert_eq!(e.message, outside("1e308"));
        assert_eq!(
            e.to_string(),
            format!(
                "profile: unexpected token '1e308deg' at position 13: {}",
                outside("1e308")
            )
        );
        assert_eq!(err("fall 10us to -1e300deg").message, outside("-1e300"));
        assert_eq!(err("rise 10us by 1e309deg").message, outside("inf"));
        assert_eq!(err("rise 10us to 190deg").message, outside("190"));
        assert_eq!(err("fall 10us to -2.5e-13deg").message, outside("-2.5e-13"));
        let e = Profile::parse("dwell 1us", 1e300).unwrap_err();
        assert_eq!(e.token, "theta0 = 1e300 rad");
        let e = Profile::parse("dwell 1us", -2.5e-13).unwrap_err();
        assert_eq!(e.token, "theta0 = -2.5e-13 rad");
        // A total duration that overflows is refused by the timeline; its message is passed on.
        assert_eq!(
            err("dwell 1e308s; dwell 1e308s").message,
            "cannot add this segment: duration = inf is not a valid value"
        );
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
}
