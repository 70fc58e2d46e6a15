//! The folded-beam suspension built from identical fixed-free cantilevers (docs/physics.md §3, the
//! paper's Eq. 17): `n_series` cantilevers in series and `n_parallel` in parallel, so at shuttle
//! displacement X [m] each cantilever deflects u = X / (n_series L) and the restoring force is
//! `k_NF(X) = n_parallel (E I / L²) p(u)`, odd in X, and its derivatives
//! `k⁽ʲ⁾(X) = n_parallel (E I / L²) p⁽ʲ⁾(u) / (n_series L)ʲ` ([`SpringJet`]).

use super::{PhysicsError, SpringForce, SpringJet, elastica, fit};

/// Which load–deflection law p(u) of one cantilever the suspension uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StiffnessModel {
    /// Exact inextensible elastica (fast table of the elliptic-integral solution).
    Exact = 1,
    /// The paper's rational fit, Eq. 12 (odd extension for u < 0).
    RationalFit = 2,
    /// Linear beam theory p = 3u.
    Linear = 3,
}

impl StiffnessModel {
    /// Model from its FMU parameter value (1 exact, 2 rational fit, 3 linear).
    pub fn from_i32(v: i32) -> Result<Self, PhysicsError> {
        match v {
            1 => Ok(Self::Exact),
            2 => Ok(Self::RationalFit),
            3 => Ok(Self::Linear),
            _ => Err(PhysicsError::Invalid {
                what: "stiffness_model",
                value: v as f64,
            }),
        }
    }

    /// Largest |u| = |δy|/L the model accepts [1]: the exact table's end 0.95, a margin below
    /// the fit's pole (0.90 < 0.92010), and 0.95 for the linear law.
    pub fn u_limit(self) -> f64 {
        match self {
            Self::Exact | Self::Linear => elastica::U_MAX,
            Self::RationalFit => U_LIMIT_FIT,
        }
    }
}

/// Largest |u| for the rational fit, a safety margin below its pole at u ≈ 0.92010.
pub const U_LIMIT_FIT: f64 = 0.90;

/// Folded-beam suspension of the shuttle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Suspension {
    /// Young's modulus E [Pa].
    pub e: f64,
    /// Second moment of area of one cantilever's cross-section about the bending axis I [m⁴].
    pub i: f64,
    /// Length of one cantilever L [m] (half a flexible arm).
    pub l: f64,
    /// In-plane thickness (width in the bending direction) of a cantilever h [m].
    pub h: f64,
    /// Number of cantilevers in series between shuttle and anchor [1].
    pub n_series: u32,
    /// Number of such chains in parallel [1].
    pub n_parallel: u32,
    /// Load–deflection law of one cantilever.
    pub model: StiffnessModel,
}

impl Suspension {
    /// Validated suspension: E, I, L, h finite and > 0; n_series, n_parallel ≥ 1.
    pub fn new(
        e: f64,
        i: f64,
        l: f64,
        h: f64,
        n_series: u32,
        n_parallel: u32,
        model: StiffnessModel,
    ) -> Result<Self, PhysicsError> {
        for (what, value) in [("E", e), ("I", i), ("L", l), ("h", h)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PhysicsError::Invalid { what, value });
            }
        }
        for (what, n) in [("n_series", n_series), ("n_parallel", n_parallel)] {
            if n < 1 {
                return Err(PhysicsError::Invalid {
                    what,
                    value: n as f64,
                });
            }
        }
        let s = Self {
            e,
            i,
            l,
            h,
            n_series,
            n_parallel,
            model,
        };
        // products such as E I / L² must stay finite and non-zero
        let scale = s.force_scale();
        if !(scale.is_finite() && scale > 0.0 && s.x_limit().is_finite()) {
            return Err(PhysicsError::Invalid {
                what: "E I / L²",
                value: scale,
            });
        }
        Ok(s)
    }

    /// E I / L² of one cantilever [N].
    #[inline]
    fn cantilever_scale(&self) -> f64 {
        self.e * self.i / (self.l * self.l)
    }

    /// Force per unit p of the whole suspension, n_parallel E I / L² [N].
    #[inline]
    fn force_scale(&self) -> f64 {
        self.n_parallel as f64 * self.cantilever_scale()
    }

    /// Normalized deflection of one cantilever u = x / (n_series L) [1] at shuttle
    /// displacement `x` [m]. By a reciprocal, which does not wait for x: in the plant's
    /// integration x → u is on the chain from one step to the next, and a division there would
    /// add its whole latency.
    #[inline]
    pub fn u_beam(&self, x: f64) -> f64 {
        x * (1.0 / (self.n_series as f64 * self.l))
    }

    /// |x| [m] beyond which the model refuses: u_limit · n_series · L, lowered by the ulp or two
    /// that [`u_beam`](Self::u_beam)'s rounding may need, so that x_limit itself is accepted.
    pub fn x_limit(&self) -> f64 {
        let u_limit = self.model.u_limit();
        let mut x = u_limit * self.n_series as f64 * self.l;
        for _ in 0..4 {
            if self.u_beam(x) <= u_limit {
                break;
            }
            x = x.next_down();
        }
        x
    }

    /// Small-deflection stiffness K = 3 n_parallel E I / (n_series L³) [N/m].
    pub fn linear_stiffness(&self) -> f64 {
        3.0 * self.force_scale() / (self.n_series as f64 * self.l)
    }

    /// u of `x`, refused beyond the model's range or for non-finite `x`.
    #[inline]
    fn checked_u(&self, x: f64) -> Result<f64, PhysicsError> {
        let u = self.u_beam(x);
        if u.abs() <= self.model.u_limit() {
            Ok(u)
        } else if !x.is_finite() {
            Err(PhysicsError::Invalid {
                what: "x",
                value: x,
            })
        } else {
            Err(PhysicsError::OutOfRange {
                what: "x",
                value: x,
                limit: self.x_limit(),
            })
        }
    }

    /// p(u) and dp/du of the model at |u| within range (p odd, slope even).
    #[inline]
    fn p_and_slope(&self, u: f64) -> Result<(f64, f64), PhysicsError> {
        match self.model {
            StiffnessModel::Exact => elastica::p_and_slope(u),
            StiffnessModel::RationalFit => {
                let (p, dp) = fit::p_fit_and_slope(u.abs());
                Ok((p.copysign(u), dp))
            }
            StiffnessModel::Linear => Ok((3.0 * u, 3.0)),
        }
    }

    /// Restoring force k_NF(x) [N] and its slope dk_NF/dx [N/m] at shuttle displacement `x` [m].
    #[inline]
    pub fn spring_force_and_slope(&self, x: f64) -> Result<(f64, f64), PhysicsError> {
        let u = self.checked_u(x)?;
        let (p, dp) = self.p_and_slope(u)?;
        let scale = self.force_scale();
        Ok((scale * p, scale * dp / (self.n_series as f64 * self.l)))
    }

    /// Peak bending stress at the clamp of one cantilever σ [Pa] at shuttle displacement `x` [m]
    /// (Eq. 34): σ = P (L − δx) (h/2) / I with P = (E I / L²) p(u) and δx = w(u) L from the exact
    /// elastica for the exact and fitted models, δx = 0 for the linear one (Eq. 36:
    /// σ = 3 E h δy / (2 L²)). Signed like `x` (odd in x); its magnitude is the peak stress.
    #[inline]
    pub fn stress(&self, x: f64) -> Result<f64, PhysicsError> {
        let u = self.checked_u(x)?;
        let (p, w) = match self.model {
            StiffnessModel::Exact => elastica::p_and_w(u)?,
            StiffnessModel::RationalFit => (fit::p_fit(u.abs()).copysign(u), elastica::w_of_u(u)?),
            StiffnessModel::Linear => (3.0 * u, 0.0),
        };
        // (E I / L²) p · L (1 − w) · (h/2) / I = E h p (1 − w) / (2 L)
        Ok(self.e * self.h * p * (1.0 - w) / (2.0 * self.l))
    }

    /// Stress σ [Pa] (bit-identical to [`stress`](Self::stress)) and its slope dσ/dx [Pa/m] at
    /// shuttle displacement `x` [m]: with σ = E h p (1 − w) / (2 L),
    /// dσ/du = E h [p′ (1 − w) − p w′] / (2 L) and du/dx = 1 / (n_series L); p′ and w′ are the
    /// exact derivatives of the model's p(u) and of the table's w(u) (w = 0 for linear theory).
    /// Same range checks and errors as `stress`.
    pub fn stress_and_slope(&self, x: f64) -> Result<(f64, f64), PhysicsError> {
        let u = self.checked_u(x)?;
        let ((p, dp), (w, dw)) = match self.model {
            StiffnessModel::Exact => (elastica::p_and_slope(u)?, elastica::w_and_slope(u)?),
            StiffnessModel::RationalFit => {
                let (p, dp) = fit::p_fit_and_slope(u.abs());
                ((p.copysign(u), dp), elastica::w_and_slope(u)?)
            }
            StiffnessModel::Linear => ((3.0 * u, 3.0), (0.0, 0.0)),
        };
        let sigma = self.e * self.h * p * (1.0 - w) / (2.0 * self.l);
        let dsigma_du = self.e * self.h * (dp * (1.0 - w) - p * dw) / (2.0 * self.l);
        Ok((sigma, dsigma_du / (self.n_series as f64 * self.l)))
    }

    /// du_beam/dx = 1 / (n_series L) [1/m], the slope of [`u_beam`](Self::u_beam).
    pub fn u_beam_slope(&self) -> f64 {
        1.0 / (self.n_series as f64 * self.l)
    }
}

impl SpringForce for Suspension {
    /// Restoring force k_NF(x) [N] at shuttle displacement `x` [m].
    #[inline]
    fn spring_force(&self, x: f64) -> Result<f64, PhysicsError> {
        let u = self.checked_u(x)?;
        let p = match self.model {
            StiffnessModel::Exact => elastica::p_of_u(u)?,
            StiffnessModel::RationalFit => fit::p_fit(u.abs()).copysign(u),
            StiffnessModel::Linear => 3.0 * u,
        };
        Ok(self.force_scale() * p)
    }
}

impl SpringJet for Suspension {
    /// `[k, dk/dx, d²k/dx², d³k/dx³, d⁴k/dx⁴]` [N, N/m, N/m², N/m³, N/m⁴] at shuttle
    /// displacement `x` [m]: k⁽ʲ⁾(x) = n_parallel (E I / L²) p⁽ʲ⁾(u) / (n_series L)ʲ.
    ///
    /// Same range checks and errors as [`SpringForce::spring_force`] (`OutOfRange` beyond
    /// [`Suspension::x_limit`], `Invalid` for NaN); `jet[0]` is bit-identical to `spring_force(x)`
    /// and `jet[1]` equals the slope of [`Suspension::spring_force_and_slope`] to the last bit
    /// or two. k and its even derivatives are odd in x, the odd derivatives even, bit for bit.
    /// At x = ±0 the even derivatives are 0; for the rational fit this is the mean of its
    /// one-sided values, as its odd extension sign(u) p_fit(|u|) has a jump in d²k/dx² (and
    /// d⁴k/dx⁴) at x = 0. `Invalid` if a derivative overflows (only for absurdly small L).
    #[inline(always)]
    fn spring_jet(&self, x: f64) -> Result<[f64; 5], PhysicsError> {
        let u = self.checked_u(x)?;
        let [p, p1, p2, p3, p4] = match self.model {
            StiffnessModel::Exact => elastica::p_jet(u)?,
            StiffnessModel::RationalFit => {
                // odd extension: p⁽ʲ⁾(u) = sign(u)^(j+1) p_fit⁽ʲ⁾(|u|)
                let a = u.abs();
                let [p, p1, p2, p3, p4] = fit::p_fit_jet(a);
                let sign = if a > 0.0 { 1.0f64.copysign(u) } else { 0.0 };
                [p.copysign(u), p1, p2 * sign, p3, p4 * sign]
            }
            StiffnessModel::Linear => [3.0 * u, 3.0, 0.0, 0.0, 0.0],
        };
        // (n_series L)⁻ʲ by powers of one reciprocal: jet[1] may differ from the slope of
        // spring_force_and_slope (a division) in the last bit
        let scale = self.force_scale();
        let r = 1.0 / (self.n_series as f64 * self.l);
        let c1 = scale * r;
        let c2 = c1 * r;
        let c3 = c2 * r;
        let jet = [scale * p, c1 * p1, c2 * p2, c3 * p3, (c3 * r) * p4];
        // one test for all five: 0 v is ±0 for finite v, NaN for ±∞ and NaN
        let probe = jet.iter().fold(0.0, |acc, v| acc + 0.0 * v);
        if probe == 0.0 {
            Ok(jet)
        } else {
            Err(PhysicsError::Invalid {
                what: "k_NF derivative",
                value: jet.into_iter().find(|v| !v.is_finite()).unwrap_or(probe),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(model: StiffnessModel) -> Suspension {
        Suspension::new(1.4e11, 7.1458e-24, 125e-6, 3e-6, 4, 8, model).unwrap()
    }

    const MODELS: [StiffnessModel; 3] = [
        StiffnessModel::Exact,
        StiffnessModel::RationalFit,
        StiffnessModel::Linear,
    ];

    #[test]
    fn force_table_of_physics_md() {
        // docs/physics.md §3.3: X [µm], exact, fit, linear [µN] (two decimals)
        for (x, ex, fi, li) in [
            (37.72, 116.61, 122.67, 115.92),
            (70.0, 219.57, 226.93, 215.13),
            (179.5, 637.76, 637.43, 551.65),
            (190.0, 688.29, 686.98, 583.92),
        ] {
            for (model, want) in MODELS.into_iter().zip([ex, fi, li]) {
                let f = paper(model).spring_force(x * 1e-6).unwrap() * 1e6;
                assert!(
                    (f - want).abs() <= 0.005,
                    "{model:?} at {x} µm: {f} vs {want}"
                );
            }
        }
        let s = paper(StiffnessModel::Exact);
        assert!((s.linear_stiffness() - 3.0733).abs() < 5e-5);
        assert!((s.cantilever_scale() * s.l * s.l - 1.000412e-12).abs() < 5e-19);
        assert!((s.u_beam(37.72e-6) - 0.0754).abs() < 5e-5);
    }

    #[test]
    fn odd_and_slope_matches_finite_difference() {
        for model in MODELS {
            let s = paper(model);
            for k in -20..=20 {
                let x = k as f64 / 20.0 * 0.99 * s.x_limit();
                let (f, df) = s.spring_force_and_slope(x).unwrap();
                assert_eq!(f, s.spring_force(x).unwrap());
                assert_eq!(f, -s.spring_force(-x).unwrap());
                assert_eq!(s.stress(x).unwrap(), -s.stress(-x).unwrap());
                let h = 1e-10;
                let fd =
                    (s.spring_force(x + h).unwrap() - s.spring_force(x - h).unwrap()) / (2.0 * h);
                assert!(
                    ((df - fd) / df).abs() < 1e-5,
                    "{model:?} x={x}: {df} vs {fd}"
                );
            }
            let k0 = s.spring_force_and_slope(0.0).unwrap().1;
            let want = match model {
                StiffnessModel::RationalFit => s.linear_stiffness() * 27050.0 / 8347.0 / 3.0,
                _ => s.linear_stiffness(),
            };
            assert!(((k0 - want) / want).abs() < 1e-12, "{model:?}");
        }
    }

    #[test]
    fn stress_slope_matches_finite_differences() {
        for model in MODELS {
            let s = paper(model);
            let lim = s.x_limit();
            let h = 1e-6 * lim;
            for k in -49..=49 {
                let x = k as f64 / 50.0 * 0.99 * lim;
                if model == StiffnessModel::RationalFit && x == 0.0 {
                    continue; // p_fit's odd extension is smooth in p, but keep clear of 0 anyway
                }
                let (sigma, slope) = s.stress_and_slope(x).unwrap();
                assert_eq!(
                    sigma.to_bits(),
                    s.stress(x).unwrap().to_bits(),
                    "{model:?} x={x}"
                );
                let f = |d: f64| s.stress(x + d * h).unwrap();
                let fd = (8.0 * (f(1.0) - f(-1.0)) - (f(2.0) - f(-2.0))) / (12.0 * h);
                assert!(
                    (slope - fd).abs() <= 1e-7 * slope.abs(),
                    "{model:?} x={x}: {slope} vs {fd}"
                );
                // even in x (σ is odd)
                assert_eq!(slope, s.stress_and_slope(-x).unwrap().1, "{model:?} x={x}");
            }
            // at 0: the small-deflection slope 3 E h / (2 L² n_series) for exact and linear
            let (_, slope0) = s.stress_and_slope(0.0).unwrap();
            let want = match model {
                StiffnessModel::RationalFit => 27050.0 / 8347.0 / 3.0,
                _ => 1.0,
            } * 3.0
                * s.e
                * s.h
                / (2.0 * s.l * s.l * s.n_series as f64);
            assert!(
                ((slope0 - want) / want).abs() < 1e-12,
                "{model:?}: {slope0} vs {want}"
            );
            assert!(s.stress_and_slope(lim * (1.0 + 1e-12)).is_err());
            assert!(s.stress_and_slope(f64::NAN).is_err());
            assert_eq!(s.u_beam_slope(), 1.0 / (s.n_series as f64 * s.l));
        }
    }

    #[test]
    fn stress_small_deflection_limit() {
        let s = paper(StiffnessModel::Exact);
        let dy = 1e-9; // one cantilever's deflection δy [m]
        let x = dy * s.n_series as f64;
        let want = 3.0 * s.e * s.h * dy / (2.0 * s.l * s.l);
        for model in [StiffnessModel::Exact, StiffnessModel::Linear] {
            let got = paper(model).stress(x).unwrap();
            assert!(
                ((got - want) / want).abs() < 1e-9,
                "{model:?}: {got} vs {want}"
            );
        }
        // linear model is exactly Eq. 36 at any deflection
        let lin = paper(StiffnessModel::Linear);
        let x = 150e-6;
        let want = 3.0 * lin.e * lin.h * (x / 4.0) / (2.0 * lin.l * lin.l);
        assert!(((lin.stress(x).unwrap() - want) / want).abs() < 1e-14);
        // exact: P (L − δx) h / (2 I) from the direct solution
        let e = elastica::solve_deflection(s.u_beam(x)).unwrap();
        let want = s.cantilever_scale() * e.p * s.l * (1.0 - e.w) * s.h / (2.0 * s.i);
        assert!(((s.stress(x).unwrap() - want) / want).abs() < 1e-9);
    }

    #[test]
    fn refuses_out_of_range_and_nan() {
        for model in MODELS {
            let s = paper(model);
            let lim = s.x_limit();
            assert!(s.spring_force(lim).is_ok() && s.stress(-lim).is_ok());
            for x in [lim * (1.0 + 1e-12), -2.0 * lim, 1e300] {
                assert!(matches!(
                    s.spring_force(x),
                    Err(PhysicsError::OutOfRange { what: "x", .. })
                ));
                assert!(s.spring_force_and_slope(x).is_err() && s.stress(x).is_err());
            }
            assert!(matches!(
                s.spring_force(f64::NAN),
                Err(PhysicsError::Invalid { what: "x", .. })
            ));
            assert!(s.stress(f64::NAN).is_err());
            assert!(matches!(
                s.spring_force_and_slope(f64::NEG_INFINITY),
                Err(PhysicsError::Invalid { what: "x", .. })
            ));
        }
        assert!((paper(StiffnessModel::RationalFit).x_limit() - 0.9 * 500e-6).abs() < 1e-18);
        assert!((paper(StiffnessModel::Exact).x_limit() - 0.95 * 500e-6).abs() < 1e-18);
        let bad = Suspension::new(f64::NAN, 1.0, 1.0, 1.0, 1, 1, StiffnessModel::Exact);
        assert!(matches!(bad, Err(PhysicsError::Invalid { what: "E", .. })));
        assert!(Suspension::new(1.0, 1.0, -1.0, 1.0, 1, 1, StiffnessModel::Exact).is_err());
        assert!(Suspension::new(1.0, 1.0, 1.0, 1.0, 0, 1, StiffnessModel::Exact).is_err());
        assert!(Suspension::new(1e300, 1e300, 1e-300, 1.0, 1, 1, StiffnessModel::Exact).is_err());
        assert_eq!(StiffnessModel::from_i32(2), Ok(StiffnessModel::RationalFit));
        assert!(StiffnessModel::from_i32(0).is_err());
    }

    /// x on [−x_limit, x_limit] densely, with 0, ±0, tiny values and the limits.
    fn jet_points(s: &Suspension) -> Vec<f64> {
        let lim = s.x_limit();
        let mut xs: Vec<f64> = (-2000..=2000).map(|k| k as f64 / 2000.0 * lim).collect();
        xs.extend([0.0, -0.0, 1e-300, -1e-300, 1e-12, lim, -lim]);
        xs
    }

    #[test]
    fn jet_agrees_with_force_slope_and_symmetry() {
        for model in MODELS {
            let s = paper(model);
            for x in jet_points(&s) {
                let jet = s.spring_jet(x).unwrap();
                assert_eq!(
                    jet[0].to_bits(),
                    s.spring_force(x).unwrap().to_bits(),
                    "{model:?} x={x}"
                );
                let (f, df) = s.spring_force_and_slope(x).unwrap();
                assert!(
                    jet[0] == f && (jet[1] - df).abs() <= 4e-16 * df.abs(),
                    "{model:?} x={x}"
                );
                let m = s.spring_jet(-x).unwrap();
                assert_eq!(
                    m,
                    [-jet[0], jet[1], -jet[2], jet[3], -jet[4]],
                    "{model:?} x={x}"
                );
                assert!(jet.iter().all(|v| v.is_finite()));
            }
            let zero = s.spring_jet(0.0).unwrap();
            assert_eq!((zero[0], zero[2], zero[4]), (0.0, 0.0, 0.0), "{model:?}");
        }
        let lin = paper(StiffnessModel::Linear).spring_jet(1e-4).unwrap();
        let k = paper(StiffnessModel::Linear).linear_stiffness();
        assert!(((lin[1] - k) / k).abs() < 1e-15 && lin[2..] == [0.0; 3]);
    }

    #[test]
    fn jet_chain_rule_matches_finite_differences_in_x() {
        // each order against 4th-order central differences of the one below, in x itself
        for model in MODELS {
            let s = paper(model);
            let lim = s.x_limit();
            let h = 1e-5 * lim;
            for k in -40..=40 {
                let x = k as f64 / 40.0 * 0.98 * lim;
                if model == StiffnessModel::RationalFit && x.abs() < 3.0 * h {
                    continue; // the odd extension's kink: even orders jump at x = 0
                }
                let jet = s.spring_jet(x).unwrap();
                for j in 1..5 {
                    let f = |d: f64| s.spring_jet(x + d * h).unwrap()[j - 1];
                    let fd = (8.0 * (f(1.0) - f(-1.0)) - (f(2.0) - f(-2.0))) / (12.0 * h);
                    // scale of the order: its size, floored by the next lower order / x_limit
                    let scale = jet[j].abs().max(jet[j - 1].abs() / lim);
                    assert!(
                        (jet[j] - fd).abs() <= 1e-6 * scale,
                        "{model:?} x={x} order {j}: {} vs {fd}",
                        jet[j]
                    );
                }
            }
        }
    }

    #[test]
    fn jet_refuses_like_spring_force() {
        for model in MODELS {
            let s = paper(model);
            let lim = s.x_limit();
            for x in [
                lim * (1.0 + 1e-12),
                -2.0 * lim,
                1e300,
                f64::NAN,
                f64::INFINITY,
                -f64::INFINITY,
            ] {
                let e = s.spring_jet(x).unwrap_err();
                // same variant, fields and bound (Debug, since NaN ≠ NaN)
                let want = s.spring_force(x).unwrap_err();
                assert_eq!(format!("{e:?}"), format!("{want:?}"), "{model:?} x={x}");
            }
            // arbitrary bit patterns: never a panic, refused exactly when the force is
            let mut b: u64 = 0x9e37_79b9_7f4a_7c15;
            for _ in 0..20_000 {
                b ^= b << 13;
                b ^= b >> 7;
                b ^= b << 17;
                let x = f64::from_bits(b);
                assert_eq!(s.spring_jet(x).is_ok(), s.spring_force(x).is_ok(), "{x:e}");
            }
        }
        // fit: the one-sided second derivatives at x → ±0 differ in sign (kink of the odd
        // extension), and the value at 0 is their mean
        let fit = paper(StiffnessModel::RationalFit);
        let right = fit.spring_jet(1e-300).unwrap()[2];
        assert!(right < 0.0 && fit.spring_jet(-1e-300).unwrap()[2] == -right);
        // derivatives that overflow are refused, the force is still given
        let tiny = Suspension::new(1.0, 1e-300, 1e-160, 1.0, 4, 8, StiffnessModel::Exact).unwrap();
        let x = 0.5 * tiny.x_limit();
        assert!(tiny.spring_force(x).is_ok());
        assert!(matches!(
            tiny.spring_jet(x),
            Err(PhysicsError::Invalid { .. })
        ));
    }
}
