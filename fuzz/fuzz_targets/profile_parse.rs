//! Fuzz target: `Profile::parse` on arbitrary text.
//!
//! Input: the text itself, with θ0 = 30° (the model description's start value); or, when the
//! first byte is 0xFF (never the first byte of UTF-8), two bytes that pick θ0 in (0, π) followed
//! by the text. Bytes that are not UTF-8 are replaced (lossy decoding), so every input is a text.
//!
//! Properties: parsing never panics; an error names a byte position inside the text, on a
//! character boundary, where the token it quotes is written; a parsed profile is a chain of
//! segments with positive durations whose angles stay strictly inside (0, π) at all times.
#![no_main]

use compliant_physics::control::profile::{Profile, ProfileError};
use libfuzzer_sys::fuzz_target;
use std::f64::consts::PI;

fn split(data: &[u8]) -> (f64, &[u8]) {
    match data {
        [0xFF, hi, lo, text @ ..] => {
            let k = u16::from_be_bytes([*hi, *lo]) as f64;
            (PI * (k + 0.5) / 65536.0, text)
        }
        _ => (PI / 6.0, data),
    }
}

fn check_error(text: &str, e: &ProfileError) {
    assert!(
        e.position <= text.len(),
        "error position {} beyond the text ({} bytes): {e}",
        e.position,
        text.len()
    );
    assert!(
        text.is_char_boundary(e.position),
        "error position {} is inside a character: {e}",
        e.position
    );
    assert!(
        text[e.position..].starts_with(&e.token),
        "error quotes '{}' but the text at {} is {:?}",
        e.token,
        e.position,
        &text[e.position..]
    );
    assert!(
        !e.message.is_empty(),
        "error without a message at {}",
        e.position
    );
    let shown = e.to_string();
    assert!(
        shown.contains(&format!("position {}", e.position)),
        "the message does not name the position: {shown}"
    );
}

fn check_profile(theta0: f64, p: &Profile) {
    assert_eq!(p.theta0().to_bits(), theta0.to_bits());
    let duration = p.duration();
    assert!(
        duration.is_finite() && duration > 0.0,
        "duration {duration}"
    );
    let mut t_end = 0.0_f64;
    let mut theta_end = theta0;
    for s in p.segments() {
        assert_eq!(
            s.t_start.to_bits(),
            t_end.to_bits(),
            "segments are not contiguous"
        );
        assert_eq!(s.theta_start.to_bits(), theta_end.to_bits(), "angle jumps");
        assert!(s.duration.is_finite() && s.duration > 0.0);
        assert!(
            s.theta_end > 0.0 && s.theta_end < PI,
            "theta_end {}",
            s.theta_end
        );
        t_end += s.duration;
        theta_end = s.theta_end;
    }
    assert_eq!(t_end.to_bits(), duration.to_bits());
    let (lo, hi) = p.theta_bounds();
    assert!(lo > 0.0 && hi < PI && lo <= hi, "bounds ({lo}, {hi})");
    let slack = 1e-9;
    let probe = |t: f64| {
        let (theta, omega, alpha) = p.theta(t);
        assert!(
            theta.is_finite() && omega.is_finite() && alpha.is_finite(),
            "theta({t}) = ({theta}, {omega}, {alpha})"
        );
        assert!(
            theta >= lo - slack && theta <= hi + slack,
            "theta({t}) = {theta} outside ({lo}, {hi})"
        );
    };
    // A bounded number of probes, so that long profiles stay fast.
    let step = (p.segments().len() / 64).max(1);
    for s in p.segments().iter().step_by(step) {
        for f in [0.0, 0.25, 0.5, 0.75, 1.0] {
            probe(s.t_start + f * s.duration);
        }
    }
    for t in [-1.0, 0.0, duration, 2.0 * duration, f64::MAX] {
        probe(t);
    }
}

fuzz_target!(|data: &[u8]| {
    let (theta0, raw) = split(data);
    let text = String::from_utf8_lossy(raw);
    match Profile::parse(&text, theta0) {
        Ok(profile) => check_profile(theta0, &profile),
        Err(e) => {
            assert!(
                Profile::preset(&text).is_none(),
                "preset {text:?} refused: {e}"
            );
            check_error(&text, &e);
        }
    }
});
