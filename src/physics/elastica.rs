//! Exact inextensible elastica of a fixed-free cantilever under a vertical tip load
//! (docs/physics.md §1): the direct solution from the elliptic integrals, and a fast evaluator of
//! its inverse p(u), dp/du and w(u) for use inside the ODE right-hand side.
//!
//! All quantities are dimensionless: p = P L²/(E I) [1], u = δy/L [1], w = δx/L [1]; the tip
//! angle φ0 is in radians. p and u are odd in each other, w is even, φ0 is odd.
//!
//! The fast evaluator is a piecewise Chebyshev interpolant generated at build time
//! (`build_support/elastica_table.rs`) from the same exact solver, stored as power series in
//! each sub-interval's local variable and summed by Estrin's scheme; its relative error against
//! the direct solution is below 1e-9 on |u| ≤ [`U_MAX`] (checked by the tests). The same table
//! gives the first four derivatives of p(u) for Taylor-series integration ([`p_jet`]).

mod exact;

pub use exact::{Elastica, P_MAX, U_MAX_DIRECT};

use super::PhysicsError;

include!(concat!(env!("OUT_DIR"), "/elastica_table.rs"));

/// 2^(o+1) for octave o of v = 1 − u (octave o holds v ∈ [2^-(o+1), 2^-o)).
const OCTAVE_SCALE: [f64; TABLE_OCTAVES] = {
    let mut s = [0.0; TABLE_OCTAVES];
    let mut o = 0;
    let mut x = 2.0;
    while o < TABLE_OCTAVES {
        s[o] = x;
        x *= 2.0;
        o += 1;
    }
    s
};

/// Direct (exact, slow: about a microsecond) shape under the normalized tip load `p`,
/// |p| ≤ [`P_MAX`]. Negative p gives the mirrored shape.
pub fn solve_load(p: f64) -> Result<Elastica, PhysicsError> {
    if !p.is_finite() {
        return Err(PhysicsError::Invalid {
            what: "p",
            value: p,
        });
    }
    if p.abs() > P_MAX {
        return Err(PhysicsError::OutOfRange {
            what: "p",
            value: p,
            limit: P_MAX,
        });
    }
    let e = exact::from_load(p.abs()).ok_or(PhysicsError::Invalid {
        what: "p",
        value: p,
    })?;
    Ok(mirror(e, p.is_sign_negative()))
}

/// Direct (exact, slow) shape at the normalized tip deflection `u`, |u| ≤ [`U_MAX_DIRECT`]:
/// the inverse p(u) by bracketed root finding on the monotone u(φ0).
pub fn solve_deflection(u: f64) -> Result<Elastica, PhysicsError> {
    if !u.is_finite() {
        return Err(PhysicsError::Invalid {
            what: "u",
            value: u,
        });
    }
    if u.abs() > U_MAX_DIRECT {
        return Err(PhysicsError::OutOfRange {
            what: "u",
            value: u,
            limit: U_MAX_DIRECT,
        });
    }
    let e = exact::from_deflection(u.abs()).ok_or(PhysicsError::Invalid {
        what: "u",
        value: u,
    })?;
    Ok(mirror(e, u.is_sign_negative()))
}

/// Odd symmetry: the shape under −P is the mirror image of the one under P.
fn mirror(e: Elastica, negative: bool) -> Elastica {
    if negative {
        Elastica {
            p: -e.p,
            u: -e.u,
            w: e.w,
            phi0: -e.phi0,
        }
    } else {
        e
    }
}

/// The power series `m` (Σ m_j t^j) at t ∈ [−1, 1] by Estrin's scheme: neighbours paired as
/// m_2i + m_2i+1 t, then the pairs paired with t², and so on, so that the sum is ⌈log₂ N⌉
/// dependent multiply-adds deep (Horner's rule and Clenshaw's recurrence are N deep).
#[inline(always)]
fn estrin<const N: usize>(m: &[f64; N], t: f64) -> f64 {
    let [sum] = estrin_lanes(&m.map(|c| [c]), t);
    sum
}

/// [`estrin`] of L power series at once, `m[k][l]` being coefficient k of series l; the lanes
/// perform the same operations side by side. Up to 16 terms. Every `Option` below is decided by
/// the constant N, so the code compiles to exactly the multiply-adds the terms need.
#[inline(always)]
fn estrin_lanes<const N: usize, const L: usize>(m: &[[f64; L]; N], t: f64) -> [f64; L] {
    const { assert!(N >= 1 && N <= 16) };
    // lo + hi·x lane by lane, or whichever of the two exists
    let join = |lo: Option<[f64; L]>, hi: Option<[f64; L]>, x: f64| match (lo, hi) {
        (Some(lo), Some(hi)) => Some(std::array::from_fn(|l| lo[l] + hi[l] * x)),
        (lo, None) => lo,
        (None, hi) => hi,
    };
    let term = |i: usize| (i < N).then(|| m[i]);
    let t2 = t * t;
    let t4 = t2 * t2;
    let pair = |i: usize| join(term(i), term(i + 1), t);
    let quad = |i: usize| join(pair(i), pair(i + 2), t2);
    let oct = |i: usize| join(quad(i), quad(i + 4), t4);
    let sum = join(oct(0), oct(8), t4 * t4);
    sum.unwrap_or([0.0; L])
}

/// Table row, local variable t ∈ [−1, 1] and dt/du for 0 ≤ a ≤ U_MAX.
/// The octave of v = 1 − a is read from v's binary exponent; t grows with v (falls with u).
#[inline(always)]
fn locate(a: f64) -> (usize, f64, f64) {
    let v = 1.0 - a; // in [0.05, 1]
    let exponent = ((v.to_bits() >> 52) & 0x7ff) as i64 - 1023; // floor(log2 v) ∈ [−5, 0]
    let o = ((-1 - exponent).max(0) as usize).min(TABLE_OCTAVES - 1);
    let scale = OCTAVE_SCALE[o];
    // fraction of the octave in [0, 1] (exact: scaling by a power of two, then Sterbenz)
    let x = (v * scale - 1.0) * TABLE_PER_OCTAVE as f64;
    let j = (x as usize).min(TABLE_PER_OCTAVE - 1);
    let t = 2.0 * (x - j as f64) - 1.0;
    (
        o * TABLE_PER_OCTAVE + j,
        t,
        -2.0 * TABLE_PER_OCTAVE as f64 * scale,
    )
}

/// Checks |u| ≤ U_MAX and finiteness.
#[inline(always)]
fn check_u(u: f64) -> Result<f64, PhysicsError> {
    let a = u.abs();
    if a <= U_MAX {
        Ok(a)
    } else if !u.is_finite() {
        Err(PhysicsError::Invalid {
            what: "u",
            value: u,
        })
    } else {
        Err(PhysicsError::OutOfRange {
            what: "u",
            value: u,
            limit: U_MAX,
        })
    }
}

/// Fast normalized load p(u) [1] of the exact elastica at normalized deflection u [1],
/// |u| ≤ [`U_MAX`] (odd in u).
#[inline]
pub fn p_of_u(u: f64) -> Result<f64, PhysicsError> {
    let a = check_u(u)?;
    let (i, t, _) = locate(a);
    let g = estrin(&G_POLY[i], t);
    let q = 1.0 - a;
    Ok((g * a / (q * q)).copysign(u))
}

/// Fast p(u) [1] and its slope dp/du [1] (odd and even in u respectively), |u| ≤ [`U_MAX`].
#[inline]
pub fn p_and_slope(u: f64) -> Result<(f64, f64), PhysicsError> {
    let a = check_u(u)?;
    let (i, t, dt_du) = locate(a);
    let g = estrin(&G_POLY[i], t);
    let dg = estrin(&DG_POLY[i], t) * dt_du; // dg/du
    let q = 1.0 - a;
    let q2 = q * q;
    let p = g * a / q2; // same rounding as p_of_u
    // p = g u / (1 − u)²  ⇒  dp/du = [g' u (1 − u) + g (1 + u)] / (1 − u)³
    let dp = (dg * a * q + g * (1.0 + a)) / (q2 * q);
    Ok((p.copysign(u), dp))
}

/// Fast p(u) and its first four derivatives in u, `[p, dp/du, d²p/du², d³p/du³, d⁴p/du⁴]`
/// (all dimensionless), at normalized deflection u [1], |u| ≤ [`U_MAX`].
///
/// p and its even derivatives are odd in u, the odd derivatives even (bit for bit); at u = ±0
/// the even derivatives are exactly 0, as for the odd function p. `jet[0]` is bit-identical to
/// [`p_of_u`] and `jet[1]` to the slope of [`p_and_slope`].
///
/// With p = g q, q(u) = u/(1 − u)², the derivatives dᵏg/dtᵏ (k = 2, 3, 4) come from their own
/// build-time series (`build_support/elastica_table.rs`), summed at the same t of the
/// same sub-interval and scaled by (dt/du)ᵏ. Leibniz' rule with the closed form
/// q⁽ᵐ⁾ = m! (m + u)/v^(m+2), v = 1 − u, collapses to
/// p⁽ⁿ⁾ = n! [(n + u) Aₙ − Bₙ] / v^(n+2), with Eₖ = vᵏ g⁽ᵏ⁾(u)/k!, Aₙ = Σ_{k≤n} Eₖ and
/// Bₙ = Σ_{k≤n} k Eₖ.
///
/// Relative accuracy against the direct solution, dense grid on |u| ≤ 0.95: ≈ 1e-10 in dp/du,
/// ≈ 1e-9 in d²p/du² and d³p/du³, ≈ 1e-8 in d⁴p/du⁴ (the higher series are fitted
/// independently of g's 10-term series, so they are not exactly its derivatives; they differ
/// from them by no more than that).
#[inline(always)]
pub fn p_jet(u: f64) -> Result<[f64; 5], PhysicsError> {
    let a = check_u(u)?;
    let (i, t, dt_du) = locate(a);
    let g = estrin(&G_POLY[i], t);
    let g1 = estrin(&DG_POLY[i], t);
    let [g2, g3, g4] = estrin_lanes(&DJET_POLY[i], t);
    let q = 1.0 - a; // v
    let q2 = q * q;
    let p = g * a / q2; // same rounding as p_of_u
    let dg = g1 * dt_du;
    let dp = (dg * a * q + g * (1.0 + a)) / (q2 * q); // same rounding as p_and_slope
    // Eₖ = vᵏ dᵏg/duᵏ / k! = (v dt/du)ᵏ dᵏg/dtᵏ / k!
    let s = dt_du * q;
    let s2 = s * s;
    let e1 = g1 * s;
    let e2 = g2 * (0.5 * s2);
    let e3 = g3 * (s2 * s * (1.0 / 6.0));
    let e4 = g4 * (s2 * s2 * (1.0 / 24.0));
    let a2 = g + e1 + e2;
    let a3 = a2 + e3;
    let b2 = e1 + 2.0 * e2;
    let b3 = b2 + 3.0 * e3;
    let r = 1.0 / q;
    let r4 = (r * r) * (r * r);
    let d2 = ((2.0 + a) * a2 - b2) * (2.0 * r4);
    let d3 = ((3.0 + a) * a3 - b3) * (6.0 * r4 * r);
    let d4 = ((4.0 + a) * (a3 + e4) - (b3 + 4.0 * e4)) * (24.0 * r4 * (r * r));
    // odd extension: p⁽ʲ⁾(−u) = (−1)^(j+1) p⁽ʲ⁾(u); the even orders vanish at u = 0
    let sign = if a > 0.0 { 1.0f64.copysign(u) } else { 0.0 };
    Ok([p.copysign(u), dp, d2 * sign, d3, d4 * sign])
}

/// Fast p(u) [1] (odd) and w(u) [1] (even) together, |u| ≤ [`U_MAX`].
#[inline]
pub fn p_and_w(u: f64) -> Result<(f64, f64), PhysicsError> {
    let a = check_u(u)?;
    let (i, t, _) = locate(a);
    let g = estrin(&G_POLY[i], t);
    let q = 1.0 - a;
    let w = estrin(&H_POLY[i], t) * a * a;
    Ok(((g * a / (q * q)).copysign(u), w))
}

/// Fast normalized axial shortening w(u) [1] (even in u), |u| ≤ [`U_MAX`].
#[inline]
pub fn w_of_u(u: f64) -> Result<f64, PhysicsError> {
    let a = check_u(u)?;
    let (i, t, _) = locate(a);
    Ok(estrin(&H_POLY[i], t) * a * a)
}

/// The derivative in t of the power series `m` (Σ j m_j t^(j−1)), by Horner's rule: only for
/// sensitivities (directional derivatives), off the integrator's path.
#[inline]
fn power_series_slope<const N: usize>(m: &[f64; N], t: f64) -> f64 {
    let mut sum = 0.0;
    for j in (1..N).rev() {
        sum = sum * t + j as f64 * m[j];
    }
    sum
}

/// Fast w(u) [1] (even in u) and its slope dw/du [1] (odd), |u| ≤ [`U_MAX`]. `w` is
/// bit-identical to [`w_of_u`]; the slope is the exact derivative of the table's w(u) = h(u) u²
/// (its power series differentiated term by term), so it agrees with finite differences of
/// [`w_of_u`] to their own error.
#[inline]
pub fn w_and_slope(u: f64) -> Result<(f64, f64), PhysicsError> {
    let a = check_u(u)?;
    let (i, t, dt_du) = locate(a);
    let h = estrin(&H_POLY[i], t);
    let dh = power_series_slope(&H_POLY[i], t) * dt_du; // dh/du
    let w = h * a * a;
    // w = h u²  ⇒  dw/du = h' u² + 2 h u
    let dw = (dh * a + 2.0 * h) * a;
    Ok((w, dw.copysign(u)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    /// Checks `x` against a table entry given as text, to the digits given (half a unit in
    /// the last place, plus 1e-8 relative as asked).
    fn agrees(x: f64, given: &str) -> bool {
        let v: f64 = given.parse().unwrap();
        let decimals = given.split('.').nth(1).map_or(0, str::len) as i32;
        let half_ulp = 0.5 * 10f64.powi(-decimals);
        (x - v).abs() <= half_ulp.max(1e-8 * v.abs()) * (1.0 + 1e-9)
    }

    /// docs/physics.md §1.5 table: p, u, w, φ0 [deg]. In its first row the trailing zeros of
    /// u = 0.0033333000 and w = 0.0000066700 are padding (5 and 3 significant digits: the
    /// series gives u = 0.00333329524, w = 0.00000666654), so they are compared to those digits.
    const TABLE1: [(&str, &str, &str, &str); 10] = [
        ("0.01", "0.0033333", "0.00000667", "0.2865"),
        ("0.1", "0.0332953", "0.0006654", "2.8622"),
        ("0.3", "0.0989907513", "0.0058993801", "8.524680"),
        ("0.5", "0.16214358", "0.01591896", "14.0107"),
        ("1", "0.3017207738", "0.0564332363", "26.433520"),
        ("2", "0.4934574804", "0.1606417208", "44.790966"),
        ("3", "0.6032534411", "0.2544201846", "56.494610"),
        ("5", "0.71379152", "0.38762836", "69.6355"),
        ("10", "0.8106090249", "0.5549955978", "81.949325"),
        ("50", "0.9171554473", "0.8000003960", "89.838745"),
    ];

    #[test]
    fn direct_solution_matches_table() {
        for (p, u, w, phi) in TABLE1 {
            let e = solve_load(p.parse().unwrap()).unwrap();
            assert!(agrees(e.u, u), "p={p}: u={} vs {u}", e.u);
            assert!(agrees(e.w, w), "p={p}: w={} vs {w}", e.w);
            assert!(
                agrees(e.phi0.to_degrees(), phi),
                "p={p}: phi0={} vs {phi}",
                e.phi0.to_degrees()
            );
        }
    }

    #[test]
    fn inverse_matches_table() {
        for (p, u, _, _) in TABLE1 {
            let pv: f64 = p.parse().unwrap();
            let e = solve_load(pv).unwrap();
            let back = solve_deflection(e.u).unwrap();
            assert!(rel(back.p, pv) < 1e-13, "p={p}: {}", back.p);
            assert!(rel(back.w, e.w) < 1e-12, "p={p}");
            let _ = u;
        }
        // docs/physics.md §2: p exact at given u
        for (u, p) in [
            (0.001, "0.0030000"),
            (0.07, "0.211064"),
            (0.18, "0.558702"),
            (0.30, "0.993098"),
            (0.356, "1.231451"),
            (0.50, "2.046504"),
            (0.70, "4.642659"),
            (0.80, "9.075038"),
        ] {
            let e = solve_deflection(u).unwrap();
            assert!(agrees(e.p, p), "u={u}: p={} vs {p}", e.p);
            assert!(rel(e.u, u) < 1e-15);
        }
    }

    /// The paper's Legendre forms (docs/physics.md §1.2), evaluated with `ellip`'s K, F, E and
    /// E(φ, k).
    fn legendre(phi0: f64) -> (f64, f64, f64) {
        let s = phi0.sin();
        let m = 0.5 * (1.0 + s);
        let theta1 = (1.0 / (2.0 * m).sqrt()).asin();
        let sqrt_p = ellip::ellipk(m).unwrap() - ellip::ellipf(theta1, m).unwrap();
        let p = sqrt_p * sqrt_p;
        let u =
            1.0 - 2.0 / sqrt_p * (ellip::ellipe(m).unwrap() - ellip::ellipeinc(theta1, m).unwrap());
        let w = 1.0 - (2.0 * s / p).sqrt();
        (p, u, w)
    }

    #[test]
    fn agrees_with_paper_legendre_forms() {
        for deg in [5.0, 15.0, 25.0, 35.0, 45.0, 60.0, 75.0, 85.0, 89.0] {
            let (p, u, w) = legendre(f64::to_radians(deg));
            let e = solve_load(p).unwrap();
            assert!(rel(e.u, u) < 1e-12, "deg={deg}: {} vs {u}", e.u);
            assert!(rel(e.w, w) < 1e-9, "deg={deg}: {} vs {w}", e.w);
            assert!(rel(e.phi0.to_degrees(), deg) < 1e-11);
        }
    }

    #[test]
    fn small_load_limit() {
        for p in [1e-300, 1e-12, 1e-7, 1e-6, 2e-6, 1e-5, 1e-4, 1e-3] {
            let e = solve_load(p).unwrap();
            let p2 = p * p;
            let u = p / 3.0 * (1.0 - 4.0 / 35.0 * p2);
            let w = p2 / 15.0 * (1.0 - 4.0 / 21.0 * p2);
            assert!(rel(e.u, u) < 5e-15 + p2 * p2, "p={p}: {} vs {u}", e.u);
            assert!(
                e.w == w || rel(e.w, w) < 1e-13 + p2 * p2,
                "p={p}: {} vs {w}",
                e.w
            );
            let back = solve_deflection(e.u).unwrap();
            assert!(rel(back.p, p) < 5e-15, "p={p}: {}", back.p);
        }
        assert_eq!(solve_load(0.0).unwrap().u, 0.0);
        assert_eq!(solve_deflection(0.0).unwrap().p, 0.0);
    }

    #[test]
    fn continuity_across_routes_and_monotone() {
        let mut last = solve_deflection(0.0).unwrap();
        for k in 1..=990 {
            let u = k as f64 * 1e-3;
            let e = solve_deflection(u).unwrap();
            // φ0 is within an ulp of π/2 at the top of the range
            assert!(e.p > last.p && e.w > last.w && e.phi0 >= last.phi0, "u={u}");
            last = e;
        }
        // across σ = 0.4 (switch of routes): both sides agree smoothly
        let s = exact_switch_p();
        let a = solve_load(s * (1.0 - 1e-12)).unwrap();
        let b = solve_load(s * (1.0 + 1e-12)).unwrap();
        assert!(rel(a.u, b.u) < 1e-11 && rel(a.w, b.w) < 1e-11);
    }

    /// p at sin φ0 = 0.4, where the solver changes route.
    fn exact_switch_p() -> f64 {
        legendre(0.4f64.asin()).0
    }

    #[test]
    fn large_loads_and_errors() {
        let e = solve_load(P_MAX).unwrap();
        assert!(e.u > 0.99 && e.u < 1.0 && e.w < 1.0);
        let e = solve_deflection(U_MAX_DIRECT).unwrap();
        assert!(rel(e.u, U_MAX_DIRECT) < 1e-14 && e.p > 1000.0);
        assert!(matches!(
            solve_load(f64::NAN),
            Err(PhysicsError::Invalid { .. })
        ));
        assert!(matches!(
            solve_load(1e5),
            Err(PhysicsError::OutOfRange { .. })
        ));
        assert!(matches!(
            solve_deflection(1.0),
            Err(PhysicsError::OutOfRange { .. })
        ));
        assert!(matches!(
            solve_deflection(f64::INFINITY),
            Err(PhysicsError::Invalid { .. })
        ));
        let m = solve_load(-2.0).unwrap();
        let e = solve_load(2.0).unwrap();
        assert_eq!((m.u, m.w, m.phi0), (-e.u, e.w, -e.phi0));
    }

    #[test]
    fn log_sweeps_never_fail_and_round_trip() {
        for k in 0..=3240 {
            let p = 10f64.powf(-320.0 + k as f64 * 0.1).min(P_MAX);
            let e = solve_load(p).unwrap();
            assert!(e.u.is_finite() && e.w.is_finite() && e.u < 1.0, "p={p:e}");
            if p > 1e-300 && e.u <= U_MAX_DIRECT {
                let back = solve_deflection(e.u).unwrap();
                assert!(rel(back.p, p) < 1e-12, "p={p:e}: {:e}", back.p);
            }
        }
        for k in 0..=3200 {
            let u = 10f64.powf(-320.0 + k as f64 * 0.1).min(U_MAX_DIRECT);
            let e = solve_deflection(u).unwrap();
            assert!(e.p.is_finite() && e.p > 0.0, "u={u:e}");
        }
    }

    #[test]
    fn w_slope_matches_finite_differences() {
        // the slope of the table's own w(u), against central differences of w_of_u within one
        // sub-interval (4th order, step far below the sub-interval's width; the points keep
        // clear of the sub-intervals' ends, where the pieces' slopes differ by ~1e-7), and odd
        for k in -189..=188 {
            let u = (k as f64 + 0.37) / 200.0;
            let (w, dw) = w_and_slope(u).unwrap();
            assert_eq!(w.to_bits(), w_of_u(u).unwrap().to_bits(), "u={u}");
            let (_, dw_minus) = w_and_slope(-u).unwrap();
            assert_eq!(dw, -dw_minus, "u={u}");
            let h = 1e-6 * (1.0 - u.abs());
            let f = |d: f64| w_of_u(u + d * h).unwrap();
            let fd = (8.0 * (f(1.0) - f(-1.0)) - (f(2.0) - f(-2.0))) / (12.0 * h);
            // dw/du ~ 6u/5 near 0: scale by the slope, floored by 1e-3 (w's own rounding)
            assert!(
                (dw - fd).abs() <= 1e-7 * dw.abs().max(1e-3),
                "u={u}: {dw} vs {fd}"
            );
        }
        assert_eq!(w_and_slope(0.0).unwrap(), (0.0, 0.0));
        // small deflections: w ≈ 3u²/5, dw/du ≈ 6u/5
        let (_, dw) = w_and_slope(1e-4).unwrap();
        assert!((dw / 1.2e-4 - 1.0).abs() < 1e-6, "{dw}");
        assert!(w_and_slope(0.96).is_err() && w_and_slope(f64::NAN).is_err());
    }

    #[test]
    fn fast_table_accuracy() {
        let n = 10_000;
        let (mut ep, mut ed, mut ew) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..=n {
            let u = (k as f64 / n as f64 * U_MAX).max(1e-7);
            let e = solve_deflection(u).unwrap();
            let (p, dp) = p_and_slope(u).unwrap();
            assert_eq!(p, p_of_u(u).unwrap());
            assert_eq!((p, w_of_u(u).unwrap()), p_and_w(u).unwrap());
            ep = ep.max(rel(p, e.p));
            ew = ew.max(rel(w_of_u(u).unwrap(), e.w));
            // slope vs central difference of the exact solution
            let du = 1e-5 * u.clamp(1e-3, 0.01);
            let lo = solve_deflection(u - du).unwrap().p;
            let hi = solve_deflection((u + du).min(U_MAX_DIRECT)).unwrap().p;
            let fd = (hi - lo) / ((u + du).min(U_MAX_DIRECT) - (u - du));
            if k % 10 == 0 {
                ed = ed.max(rel(dp, fd));
            }
        }
        eprintln!("fast table max rel error: p {ep:e}, dp/du {ed:e}, w {ew:e}");
        assert!(ep <= 1e-9 && ew <= 1e-9, "p {ep:e}, w {ew:e}");
        assert!(ed <= 1e-7, "dp/du {ed:e}");
        // ends and symmetry
        assert_eq!(p_of_u(0.0).unwrap(), 0.0);
        assert_eq!(p_of_u(-0.3).unwrap(), -p_of_u(0.3).unwrap());
        assert_eq!(w_of_u(-0.3).unwrap(), w_of_u(0.3).unwrap());
        assert!((p_and_slope(0.0).unwrap().1 - 3.0).abs() < 1e-9);
        assert!(rel(p_of_u(U_MAX).unwrap(), solve_deflection(U_MAX).unwrap().p) < 1e-9);
        assert!(matches!(
            p_of_u(f64::NAN),
            Err(PhysicsError::Invalid { .. })
        ));
        assert!(matches!(
            p_of_u(-0.951),
            Err(PhysicsError::OutOfRange { .. })
        ));
        assert!(matches!(
            w_of_u(f64::NEG_INFINITY),
            Err(PhysicsError::Invalid { .. })
        ));
    }

    /// Fornberg's finite-difference weights `w[d][i]` for the d-th derivative (d ≤ `m`) at 0
    /// from values at the nodes `x`.
    fn fornberg(x: &[f64], m: usize) -> Vec<Vec<f64>> {
        let n = x.len();
        let mut c = vec![vec![0.0; m + 1]; n];
        c[0][0] = 1.0;
        let (mut c1, mut c4) = (1.0, x[0]);
        for i in 1..n {
            let mn = i.min(m);
            let (mut c2, c5) = (1.0, c4);
            c4 = x[i];
            for j in 0..i {
                let c3 = x[i] - x[j];
                c2 *= c3;
                if j == i - 1 {
                    for k in (1..=mn).rev() {
                        c[i][k] = c1 * (k as f64 * c[i - 1][k - 1] - c5 * c[i - 1][k]) / c2;
                    }
                    c[i][0] = -c1 * c5 * c[i - 1][0] / c2;
                }
                for k in (1..=mn).rev() {
                    c[j][k] = (c4 * c[j][k] - k as f64 * c[j][k - 1]) / c3;
                }
                c[j][0] *= c4 / c3;
            }
            c1 = c2;
        }
        (0..=m).map(|d| c.iter().map(|r| r[d]).collect()).collect()
    }

    /// p and its first four derivatives at u by 11-point central differences of step `h` on
    /// the direct solution (orders of accuracy 10, 10, 8, 8 in h); `w` from [`fornberg`] on
    /// the nodes −5..=5.
    fn direct_jet(u: f64, h: f64, w: &[Vec<f64>]) -> [f64; 5] {
        let vals: Vec<f64> = (-5..=5)
            .map(|i| solve_deflection(u + i as f64 * h).unwrap().p)
            .collect();
        let mut out = [vals[5], 0.0, 0.0, 0.0, 0.0];
        for (d, o) in out.iter_mut().enumerate().skip(1) {
            let s: f64 = w[d].iter().zip(&vals).map(|(a, b)| a * b).sum();
            *o = s / h.powi(d as i32);
        }
        out
    }

    /// Dense grid of u in [0, U_MAX]: steps of 1e-3 plus both sides of every sub-interval end.
    fn jet_grid() -> Vec<f64> {
        let mut us: Vec<f64> = (0..=950).map(|k| (k as f64 * 1e-3).min(U_MAX)).collect();
        for o in 0..TABLE_OCTAVES {
            for k in 0..=TABLE_PER_OCTAVE {
                let v = (1.0 + k as f64 / TABLE_PER_OCTAVE as f64) * 0.5f64.powi(o as i32 + 1);
                let u = 1.0 - v;
                for side in [u * (1.0 - 1e-13), u, u * (1.0 + 1e-13)] {
                    if (0.0..=U_MAX).contains(&side) {
                        us.push(side);
                    }
                }
            }
        }
        us
    }

    #[test]
    fn jet_matches_derivatives_of_direct_solution() {
        let nodes: Vec<f64> = (-5..=5).map(f64::from).collect();
        let w = fornberg(&nodes, 4);
        // derivatives scale like 1/(1 − u)^(j+2): a step proportional to 1 − |u|
        let step = |u: f64| 0.015 * (1.0 - u.abs());
        // floors for the even orders, which vanish at u = 0: their size at |u| = 0.1
        let floor = direct_jet(0.1, step(0.1), &w).map(f64::abs);
        let (mut err, mut fd_err) = ([0.0f64; 5], [0.0f64; 5]);
        for a in jet_grid() {
            for u in [a, -a] {
                let reference = direct_jet(u, step(u), &w);
                let check = direct_jet(u, 1.3 * step(u), &w);
                let jet = p_jet(u).unwrap();
                for j in 0..5 {
                    let scale = if j % 2 == 0 {
                        reference[j].abs().max(floor[j])
                    } else {
                        reference[j].abs()
                    };
                    err[j] = err[j].max((jet[j] - reference[j]).abs() / scale);
                    fd_err[j] = fd_err[j].max((check[j] - reference[j]).abs() / scale);
                }
            }
        }
        let show = |e: [f64; 5]| e.map(|x| format!("{x:.1e}")).join(", ");
        eprintln!(
            "p_jet vs direct differences, max relative error per order: {}",
            show(err)
        );
        eprintln!("  (reference with step h vs 1.3 h: {})", show(fd_err));
        // the finite-difference reference itself is good to ≈ 1e-8
        assert!(fd_err[1..].iter().all(|&e| e <= 3e-8), "{fd_err:?}");
        assert!(err[0] <= 1e-12 && err[1] <= 1e-9, "{err:?}");
        assert!(
            err[2] <= 1e-8 && err[3] <= 3e-8 && err[4] <= 1e-7,
            "{err:?}"
        );
    }

    #[test]
    fn jet_agrees_with_slope_series_and_symmetry() {
        for a in jet_grid() {
            let jet = p_jet(a).unwrap();
            let (p, dp) = p_and_slope(a).unwrap();
            assert_eq!((jet[0], jet[1]), (p, dp), "u={a}");
            assert_eq!(jet[0], p_of_u(a).unwrap());
            let m = p_jet(-a).unwrap();
            assert_eq!(m, [-jet[0], jet[1], -jet[2], jet[3], -jet[4]], "u={a}");
            assert!(jet.iter().all(|v| v.is_finite()) && jet[1..].iter().all(|&v| v >= 0.0));
        }
        // small-deflection series p = 3u + (108/35) u³ + O(u⁵): p'(0) = 3, p'''(0) = 648/35
        for u in [0.0, -0.0] {
            let jet = p_jet(u).unwrap();
            assert_eq!((jet[0], jet[2], jet[4]), (u, 0.0, 0.0));
            assert!(
                rel(jet[1], 3.0) < 1e-10 && rel(jet[3], 648.0 / 35.0) < 1e-8,
                "{jet:?}"
            );
        }
        let tiny = p_jet(1e-300).unwrap();
        assert!(rel(tiny[0], 3e-300) < 1e-10 && tiny[2].abs() < 1e-6 && tiny[4].abs() < 1e-4);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(p_jet(bad), Err(PhysicsError::Invalid { .. })));
        }
        for out in [0.951, -0.951, 1.0, 1e300] {
            assert!(matches!(p_jet(out), Err(PhysicsError::OutOfRange { .. })));
        }
        assert!(p_jet(U_MAX).is_ok() && p_jet(-U_MAX).is_ok());
    }
}
