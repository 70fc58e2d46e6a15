//! Direct (slow, exact) solution of the inextensible elastica of a fixed-free cantilever of
//! length L under a vertical tip load P (docs/physics.md §1, the paper's Eq. 1–11).
//!
//! Everything is dimensionless: the load `p = P L² / (E I)`, the tip deflections `u = δy / L`
//! (along the load) and `w = δx / L` (axial shortening), the tip angle `φ0` [rad].
//! With `σ = sin φ0` the first integral of `φ'' = −p cos φ` is `φ'² = 2 p (σ − sin φ)`.
//!
//! Two evaluation routes, both free of cancellation:
//! * `σ ≤ 0.4` (small and moderate loads): the substitution `sin φ = σ (1 − t²)` turns the three
//!   integrals into smooth ones over `t ∈ [0, 1]`, `√p = √(2σ) A`, `u = B / A`, `w = C / A`
//!   with `A = ∫ dt / cos φ`, `B = ∫ sin φ / cos φ dt`, `C = ∫ (1 − cos φ) / cos φ dt`,
//!   evaluated by 20-point Gauss–Legendre quadrature (error below 1e-17 there).
//! * `σ > 0.4`: the paper's Legendre forms `√p = K(k) − F(θ1, k)` and
//!   `u = 1 − (2/√p)[E(k) − E(θ1, k)]`, written as the single integrals over `[θ1, π/2]` in
//!   Carlson's symmetric forms R_F and R_D (crate `ellip`), parameterized by the complementary
//!   parameter `m' = 1 − k² = (1 − σ)/2` so that `φ0 → π/2` (large loads) keeps full precision.
//!
//! This file depends only on `std` and `ellip` so that the build script can compile it too.

/// Shape of the loaded cantilever (all dimensionless except `phi0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elastica {
    /// Normalized tip load p = P L² / (E I) [1].
    pub p: f64,
    /// Normalized tip deflection along the load u = δy / L [1].
    pub u: f64,
    /// Normalized axial tip shortening w = δx / L [1].
    pub w: f64,
    /// Tip slope angle φ0 [rad].
    pub phi0: f64,
}

/// Largest |p| the direct solver accepts (u ≈ 0.994 there).
pub const P_MAX: f64 = 1.0e4;
/// Largest |u| the direct inverse accepts (p ≈ 3.4e3 there).
pub const U_MAX_DIRECT: f64 = 0.99;

/// Below this |p| the series `u = p/3 (1 − 4p²/35)`, `w = p²/15 (1 − 4p²/21)`,
/// `φ0 = p/2 (1 − 11p²/120)` is exact to double precision.
const P_SERIES: f64 = 1.0e-6;
/// Below this |u| the inverse series `p = 3u (1 + 4(3u)²/35)` is exact to double precision.
const U_SERIES: f64 = 1.0e-6 / 3.0;
/// σ = sin φ0 where the quadrature route hands over to the Carlson route.
const SIGMA_SWITCH: f64 = 0.4;
/// m' = (1 − σ)/2 at the switch.
const MC_SWITCH: f64 = 0.5 * (1.0 - SIGMA_SWITCH);

/// Positive nodes and weights of the 20-point Gauss–Legendre rule on [−1, 1].
const GAUSS20: [(f64, f64); 10] = [
    (0.076_526_521_133_497_34, 0.152_753_387_130_726_28),
    (0.227_785_851_141_645_07, 0.149_172_986_472_604_24),
    (0.373_706_088_715_419_55, 0.142_096_109_318_382_4),
    (0.510_867_001_950_827_1, 0.131_688_638_449_176_9),
    (0.636_053_680_726_515, 0.118_194_531_961_518_6),
    (0.746_331_906_460_150_8, 0.101_930_119_817_240_7),
    (0.839_116_971_822_218_8, 0.083_276_741_576_704_71),
    (0.912_234_428_251_326, 0.062_672_048_334_108_79),
    (0.963_971_927_277_913_8, 0.040_601_429_800_386_446),
    (0.993_128_599_185_095, 0.017_614_007_139_150_893),
];

/// Quadrature route for 0 < σ ≤ 0.4: returns (p, u, w).
/// The integrands are even in t, so ∫₀¹ f dt = Σ wᵢ f(xᵢ) over the positive nodes.
fn by_quadrature(sigma: f64) -> (f64, f64, f64) {
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for &(t, wt) in GAUSS20.iter() {
        let s = sigma * (1.0 - t * t); // sin φ
        let co = ((1.0 - s) * (1.0 + s)).sqrt(); // cos φ
        let inv = wt / co;
        a += inv;
        b += s * inv;
        c += s * s / (1.0 + co) * inv; // (1 − cos φ) = sin²φ / (1 + cos φ)
    }
    (2.0 * sigma * a * a, b / a, c / a)
}

/// Carlson route for 0 < m' ≤ 0.3 (m' = (1 − sin φ0)/2): returns (p, u, 1 − u, w).
fn by_carlson(mc: f64) -> Option<(f64, f64, f64, f64)> {
    let sigma = 1.0 - 2.0 * mc;
    let m = 1.0 - mc;
    let s2 = sigma / (1.0 + sigma); // sin²ψ1, ψ1 = π/2 − θ1
    let s = s2.sqrt();
    let x = mc / (1.0 + sigma); // m' cos²ψ1
    let y = 0.5; // m' + m sin²ψ1
    let z = mc;
    let rf = ellip::elliprf(x, y, z).ok()?;
    let rd = ellip::elliprd(x, y, z).ok()?;
    // √p = ∫₀^ψ1 dψ / √(m' + m sin²ψ)
    let sqrt_p = s * rf;
    // I = ∫₀^ψ1 sin²ψ / √(m' + m sin²ψ) dψ
    let i = mc * s * s2 / 3.0 * rd;
    let one_minus_u = 2.0 * mc + 2.0 * m * i / sqrt_p;
    let u = sigma - 2.0 * m * i / sqrt_p;
    let p = sqrt_p * sqrt_p;
    let w = 1.0 - (2.0 * sigma / p).sqrt();
    if p.is_finite() && u.is_finite() && w.is_finite() {
        Some((p, u, one_minus_u, w))
    } else {
        None
    }
}

/// Shape from σ = sin φ0 on the quadrature route.
fn shape_from_sigma(sigma: f64) -> Elastica {
    let (p, u, w) = by_quadrature(sigma);
    Elastica {
        p,
        u,
        w,
        phi0: sigma.asin(),
    }
}

/// Shape from m' = (1 − sin φ0)/2 on the Carlson route.
fn shape_from_mc(mc: f64) -> Option<Elastica> {
    let (p, u, _, w) = by_carlson(mc)?;
    Some(Elastica {
        p,
        u,
        w,
        // m' = sin²(β/2) with β = π/2 − φ0
        phi0: std::f64::consts::FRAC_PI_2 - 2.0 * mc.sqrt().asin(),
    })
}

/// Brent's root finder on [a, b]; `f(a)` and `f(b)` must have opposite signs (or one be 0).
fn brent(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> Option<f64> {
    let mut fa = f(a);
    let mut fb = f(b);
    if !(fa.is_finite() && fb.is_finite()) || fa * fb > 0.0 {
        return None;
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..200 {
        if (fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 1e-300;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol || fb == 0.0 {
            return Some(b);
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            let min1 = 3.0 * xm * q - (tol * q).abs();
            let min2 = (e * q).abs();
            if 2.0 * p < min1.min(min2) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(xm) };
        fb = f(b);
        if !fb.is_finite() {
            return None;
        }
    }
    None
}

/// Finds a sign change of the increasing function `f` by widening `[lo, hi]` within
/// `[lo_limit, hi_limit]`, then solves it.
fn solve_increasing(
    f: &impl Fn(f64) -> f64,
    mut lo: f64,
    mut hi: f64,
    lo_limit: f64,
    hi_limit: f64,
) -> Option<f64> {
    lo = lo.clamp(lo_limit, hi_limit);
    hi = hi.clamp(lo_limit, hi_limit);
    let mut step = 1.0;
    while f(lo) > 0.0 {
        if lo <= lo_limit {
            return None;
        }
        lo = (lo - step).max(lo_limit);
        step *= 2.0;
    }
    step = 1.0;
    while f(hi) < 0.0 {
        if hi >= hi_limit {
            return None;
        }
        hi = (hi + step).min(hi_limit);
        step *= 2.0;
    }
    brent(f, lo, hi)
}

/// σ and p where the two routes meet.
fn switch_point() -> Elastica {
    shape_from_sigma(SIGMA_SWITCH)
}

/// Exact shape under the normalized load `p` (0 ≤ p ≤ [`P_MAX`]); `None` outside that range
/// or for non-finite `p`.
pub fn from_load(p: f64) -> Option<Elastica> {
    if !(0.0..=P_MAX).contains(&p) {
        return None;
    }
    if p < P_SERIES {
        let p2 = p * p;
        return Some(Elastica {
            p,
            u: p / 3.0 * (1.0 - 4.0 / 35.0 * p2),
            w: p2 / 15.0 * (1.0 - 4.0 / 21.0 * p2),
            phi0: 0.5 * p * (1.0 - 11.0 / 120.0 * p2),
        });
    }
    let sw = switch_point();
    if p <= sw.p {
        // ln p = ln σ + ln 2 + 2 ln A, nearly linear in y = ln σ; A ∈ [1, A(σ_switch)].
        let ln_p = p.ln();
        let f = |y: f64| by_quadrature(y.exp()).0.ln() - ln_p;
        let y0 = (0.5 * p).ln();
        let a_sw_ln = 0.5 * (sw.p / (2.0 * SIGMA_SWITCH)).ln();
        let y = solve_increasing(
            &f,
            y0 - 2.0 * a_sw_ln - 1e-3,
            y0 + 1e-3,
            -800.0,
            SIGMA_SWITCH.ln(),
        )?;
        Some(shape_from_sigma(y.exp()))
    } else {
        // √p ≈ 0.5 − y/2 in y = ln m' for small m'.
        let sqrt_p = p.sqrt();
        let f = |y: f64| match by_carlson(y.exp()) {
            Some((pp, ..)) => sqrt_p - pp.sqrt(),
            None => f64::NAN,
        };
        let y0 = 1.0 - 2.0 * sqrt_p;
        let y = solve_increasing(&f, y0 - 1.0, y0 + 1.0, -700.0, MC_SWITCH.ln())?;
        shape_from_mc(y.exp())
    }
}

/// Exact shape at the normalized deflection `u` (0 ≤ u ≤ [`U_MAX_DIRECT`]); `None` outside that
/// range or for non-finite `u`.
pub fn from_deflection(u: f64) -> Option<Elastica> {
    if !(0.0..=U_MAX_DIRECT).contains(&u) {
        return None;
    }
    if u < U_SERIES {
        // invert u = p/3 (1 − 4p²/35): p = 3u (1 + 4 (3u)²/35)
        let p0 = 3.0 * u;
        let p = p0 * (1.0 + 4.0 / 35.0 * p0 * p0);
        return from_load(p).map(|mut e| {
            e.u = u;
            e
        });
    }
    let sw = switch_point();
    if u <= sw.u {
        // ln u nearly linear in y = ln σ (u ≈ 2σ/3 for small σ).
        let ln_u = u.ln();
        let f = |y: f64| {
            let (_, uu, _) = by_quadrature(y.exp());
            uu.ln() - ln_u
        };
        let y0 = (1.5 * u).ln();
        let y = solve_increasing(&f, y0 - 0.1, y0 + 0.3, -800.0, SIGMA_SWITCH.ln())?;
        Some(shape_from_sigma(y.exp()))
    } else {
        // 1/(1 − u) ≈ √p/0.586 ≈ −y/1.17 is nearly linear in y = ln m'.
        let g_t = 1.0 / (1.0 - u);
        let f = |y: f64| match by_carlson(y.exp()) {
            Some((_, _, omu, _)) => g_t - 1.0 / omu,
            None => f64::NAN,
        };
        let y0 = 1.0 - 2.0 * 0.5858 * g_t;
        let y = solve_increasing(&f, y0 - 1.0, y0 + 1.0, -700.0, MC_SWITCH.ln())?;
        shape_from_mc(y.exp())
    }
}
