//! The paper's rational fit of the cantilever's load–deflection curve (its Eq. 12):
//! `p_fit(u) = 27050 u / (u³ − 13470 u² + 3321 u + 8347)` with p = P L²/(E I) [1] and
//! u = δy/L [1], for u ≥ 0 (the suspension applies the odd extension for u < 0).
//!
//! Its small-deflection slope is 27050/8347 ≈ 3.2407 (8 % stiffer than the exact 3), and its
//! denominator vanishes at u = [`U_POLE`] ≈ 0.92010, past which the fitted force changes sign:
//! callers must stay well below the pole.

/// Root of the fit's denominator u³ − 13470 u² + 3321 u + 8347 in (0, 1) [1].
pub const U_POLE: f64 = 0.920_097_410_875_832_3;

/// Numerator coefficient of Eq. 12.
const A: f64 = 27050.0;

/// Denominator u³ − 13470 u² + 3321 u + 8347 and its derivative.
#[inline]
fn denominator(u: f64) -> (f64, f64) {
    let d = ((u - 13470.0) * u + 3321.0) * u + 8347.0;
    let dd = (3.0 * u - 2.0 * 13470.0) * u + 3321.0;
    (d, dd)
}

/// Fitted normalized load p_fit(u) [1] at normalized deflection u [1] (Eq. 12, as written).
#[inline]
pub fn p_fit(u: f64) -> f64 {
    A * u / denominator(u).0
}

/// p_fit(u) [1] and its slope dp_fit/du [1].
#[inline]
pub fn p_fit_and_slope(u: f64) -> (f64, f64) {
    let (d, dd) = denominator(u);
    let p = A * u / d;
    (p, (A - p * dd) / d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pole_is_root_of_denominator() {
        // bisection on (0.9, 0.95), where the denominator changes sign
        let (mut lo, mut hi) = (0.9, 0.95);
        assert!(denominator(lo).0 > 0.0 && denominator(hi).0 < 0.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if denominator(mid).0 > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!((lo - U_POLE).abs() < 4e-16, "root {lo}");
        assert!(format!("{U_POLE:.5}") == "0.92010");
        assert!(p_fit(U_POLE - 1e-6) > 1e4 && p_fit(U_POLE + 1e-6) < -1e4);
    }

    #[test]
    fn matches_physics_md_table() {
        for (u, p) in [
            (0.001, 0.0032390),
            (0.07, 0.222412),
            (0.18, 0.572261),
            (0.30, 0.998029),
            (0.356, 1.231088),
            (0.50, 2.036859),
            (0.70, 4.650343),
            (0.80, 9.079040),
        ] {
            let got = p_fit(u);
            // given to 6 decimals (7 for the first)
            assert!((got - p).abs() <= 5e-7, "u={u}: {got} vs {p}");
        }
        assert!((p_fit_and_slope(0.0).1 - 27050.0 / 8347.0).abs() < 1e-14);
    }

    #[test]
    fn slope_matches_finite_difference() {
        for u in [0.0, 0.1, 0.35, 0.6, 0.85, 0.9] {
            let h = 1e-6;
            let fd = (p_fit(u + h) - p_fit(u - h)) / (2.0 * h);
            let (p, dp) = p_fit_and_slope(u);
            assert_eq!(p, p_fit(u));
            assert!(((dp - fd) / dp).abs() < 1e-7, "u={u}: {dp} vs {fd}");
        }
    }
}
