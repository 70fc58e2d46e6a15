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

/// p_fit(u) and its first four derivatives in u, `[p, dp/du, d²p/du², d³p/du³, d⁴p/du⁴]`
/// (all dimensionless), of Eq. 12 as written (u ≥ 0 in use; the suspension applies the odd
/// extension). From p D = N with N = 27050 u, D the cubic denominator, Leibniz' rule gives
/// Σₖ C(n, k) p⁽ᵏ⁾ D⁽ⁿ⁻ᵏ⁾ = N⁽ⁿ⁾, solved for p⁽ⁿ⁾ one order after the other (D⁽⁴⁾ = 0,
/// N⁽ⁿ⁾ = 0 for n ≥ 2). `jet[0]` and `jet[1]` are bit-identical to [`p_fit`] and
/// [`p_fit_and_slope`].
#[inline]
pub fn p_fit_jet(u: f64) -> [f64; 5] {
    let (d, d1) = denominator(u);
    let d2 = 6.0 * u - 2.0 * 13470.0;
    let d3 = 6.0;
    let p = A * u / d;
    let p1 = (A - p * d1) / d;
    let r = 1.0 / d;
    let p2 = -(2.0 * p1 * d1 + p * d2) * r;
    let p3 = -(3.0 * (p2 * d1 + p1 * d2) + p * d3) * r;
    let p4 = -(4.0 * (p3 * d1 + p1 * d3) + 6.0 * p2 * d2) * r;
    [p, p1, p2, p3, p4]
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
        // docs/physics.md §2: u, p fit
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

    /// Roots of the denominator by Newton's method from rough guesses (one near the pole, one
    /// negative, one near 13470).
    fn roots() -> [f64; 3] {
        [0.92, -0.67, 13469.7].map(|mut r: f64| {
            for _ in 0..60 {
                let (d, dd) = denominator(r);
                r -= d / dd;
            }
            r
        })
    }

    #[test]
    fn jet_matches_partial_fractions() {
        // p_fit = Σᵢ cᵢ / (u − rᵢ) with cᵢ = 27050 rᵢ / D'(rᵢ), so
        // p⁽ⁿ⁾ = Σᵢ cᵢ (−1)ⁿ n! / (u − rᵢ)ⁿ⁺¹: an independent closed form of every derivative
        let r = roots();
        assert!((r[0] - U_POLE).abs() < 1e-15 && (r[0] + r[1] + r[2] - 13470.0).abs() < 1e-9);
        let c = r.map(|ri| A * ri / denominator(ri).1);
        for u in [0.0, 0.001, 0.07, 0.3, 0.356, 0.5, 0.7, 0.85, 0.9] {
            let jet = p_fit_jet(u);
            let mut fact = 1.0;
            for (n, &jn) in jet.iter().enumerate() {
                if n > 0 {
                    fact *= -(n as f64);
                }
                let want: f64 = (0..3)
                    .map(|i| c[i] * fact / (u - r[i]).powi(n as i32 + 1))
                    .sum();
                let scale: f64 = (0..3)
                    .map(|i| (c[i] * fact / (u - r[i]).powi(n as i32 + 1)).abs())
                    .sum();
                assert!(
                    (jn - want).abs() < 1e-12 * scale,
                    "u={u} n={n}: {jn} vs {want}"
                );
            }
            assert_eq!(jet[0], p_fit(u));
            assert_eq!((jet[0], jet[1]), p_fit_and_slope(u));
        }
    }

    /// Central differences of p_fit of order 2 in h for the n-th derivative, n = 1..=4.
    fn central(u: f64, h: f64, n: usize) -> f64 {
        let f = |k: f64| p_fit(u + k * h);
        match n {
            1 => (f(1.0) - f(-1.0)) / (2.0 * h),
            2 => (f(1.0) - 2.0 * f(0.0) + f(-1.0)) / (h * h),
            3 => (f(2.0) - 2.0 * (f(1.0) - f(-1.0)) - f(-2.0)) / (2.0 * h * h * h),
            _ => (f(2.0) - 4.0 * (f(1.0) + f(-1.0)) + 6.0 * f(0.0) + f(-2.0)) / (h * h * h * h),
        }
    }

    #[test]
    fn jet_matches_finite_differences() {
        // twice Richardson-extrapolated central differences of p_fit itself (order 6 in h),
        // with a step 5 % of the distance to the pole; errors measured against the size of the
        // derivative's partial-fraction terms Σᵢ |cᵢ| n! / |u − rᵢ|ⁿ⁺¹ (p'' changes sign)
        let r = roots();
        let c = r.map(|ri| A * ri / denominator(ri).1);
        let mut worst = [0.0f64; 5];
        for k in 0..=180 {
            let u = k as f64 * 0.005;
            let h = 0.05 * (U_POLE - u).min(0.5);
            let jet = p_fit_jet(u);
            let mut fact = 1.0;
            for n in 1..5 {
                fact *= n as f64;
                let scale: f64 = (0..3)
                    .map(|i| c[i].abs() * fact / (u - r[i]).abs().powi(n as i32 + 1))
                    .sum();
                let once = |h: f64| (4.0 * central(u, 0.5 * h, n) - central(u, h, n)) / 3.0;
                let fd = (16.0 * once(0.5 * h) - once(h)) / 15.0;
                worst[n] = worst[n].max(((jet[n] - fd) / scale).abs());
            }
        }
        eprintln!("p_fit_jet vs finite differences, max error per order: {worst:?}");
        assert!(worst.iter().all(|&e| e < 1e-7), "{worst:?}");
    }
}
