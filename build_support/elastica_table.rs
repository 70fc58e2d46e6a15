//! Build-time generator of the fast elastica table used by `src/physics/elastica.rs`.
//!
//! On `u ∈ [0, U_MAX]` the exact inverse elastica is tabulated as piecewise Chebyshev series
//! of two smooth, bounded transforms:
//! * `g(u) = p(u) (1 − u)² / u` (→ 3 as u → 0, → ≈ 0.343 as u → 1, where p ~ 0.343/(1 − u)²),
//! * `h(u) = w(u) / u²` (→ 3/5 as u → 0, → 1 as u → 1),
//!
//! The sub-intervals follow the binary octaves of `v = 1 − u` (v ∈ [2^-(o+1), 2^-o) for octave
//! o = 0, 1, …), each split into `PER_OCTAVE` equal parts: they shrink towards u → 1 like the
//! scale on which g varies there (∝ 1 − u), and the evaluator finds its sub-interval from the
//! bits of v with no division or logarithm.
//!
//! Alongside g come the Chebyshev series of its t-derivatives (t ∈ [−1, 1] the local variable
//! of each sub-interval), all obtained by the standard derivative recurrence on Chebyshev
//! coefficients:
//! * dg/dt from g's own series, so the evaluator's slope is the exact derivative of its p(u);
//! * d²g/dt², d³g/dt³, d⁴g/dt⁴ for the Taylor-series jet. Differentiating the 10-term
//!   interpolant four times would amplify its truncation error and the rounding noise of the
//!   samples (≈ 1e-15) by up to n⁸/105 at the ends of the sub-interval (≈ 1e-5 relative in
//!   d⁴p/du⁴). Instead g is fitted (least squares, i.e. the truncated discrete Chebyshev
//!   transform) on a window [`DERIV_WIDEN`] times wider than the sub-interval, differentiated
//!   there by the recurrence, and each derivative re-expanded (interpolated) on the
//!   sub-interval itself: the sub-interval then lies in the interior of the fitted window, where
//!   derivatives of Chebyshev series amplify errors far less (≈ 1e-8 relative in d⁴p/du⁴).
//!
//! Every series is written out as the power series in t it sums to (the same polynomial; the
//! coefficients decay fast enough that nothing cancels), so that the evaluator can sum it by
//! Estrin's scheme: ⌈log₂ n⌉ dependent multiply-adds instead of Clenshaw's n. That chain is on
//! the critical path of every integration step of the plant.
//!
//! The three higher series (8 terms each) are written interleaved, coefficient k of each side by
//! side (`DJET_POLY`), so that the evaluator sums them in lockstep from one cache-friendly row.
//!
//! The values at the Chebyshev nodes come from the same exact solver as the library
//! (`src/physics/elastica/exact.rs`, compiled here a second time), so the solver is written once.
//!
//! The output `elastica_table.rs` (Rust source of `const` items) is written into `OUT_DIR` and
//! `include!`d by the library.

#[allow(dead_code)]
#[path = "../src/physics/elastica/exact.rs"]
mod exact;

use std::fmt::Write as _;
use std::io;
use std::path::Path;

/// Upper end of the tabulated range of u = δy/L.
const U_MAX: f64 = 0.95;
/// Octaves of v = 1 − u: v ∈ [1/32, 1] covers u ≤ 0.96875.
const OCTAVES: usize = 5;
/// Equal sub-intervals per octave.
const PER_OCTAVE: usize = 4;
/// Number of Chebyshev coefficients per sub-interval (degree + 1).
const TERMS: usize = 10;
/// Width of the window the higher derivatives are fitted on, in sub-interval widths (centred).
const DERIV_WIDEN: f64 = 1.5;
/// Chebyshev nodes on that window (exact samples of g).
const DERIV_NODES: usize = 64;
/// Terms kept of the least-squares series of g on the window.
const DERIV_TERMS: usize = 16;
/// Terms of the re-expanded series of d²g/dt², d³g/dt³ and d⁴g/dt⁴ on the sub-interval.
const DERIV_LEN: usize = 8;

/// Chebyshev coefficients `a` (full-weight a₀: f(t) = Σ a_k T_k(t)) of samples `f` at the
/// first-kind nodes `t_j = cos(π (j + ½) / n)`.
fn cheb_coefficients(f: &[f64]) -> Vec<f64> {
    let n = f.len();
    (0..n)
        .map(|k| {
            let s: f64 = f
                .iter()
                .enumerate()
                .map(|(j, fj)| {
                    fj * (std::f64::consts::PI * k as f64 * (j as f64 + 0.5) / n as f64).cos()
                })
                .sum();
            if k == 0 {
                s / n as f64
            } else {
                2.0 * s / n as f64
            }
        })
        .collect()
}

/// Chebyshev coefficients of the derivative d/dt of the series `a` (same convention, one term
/// fewer).
fn cheb_derivative(a: &[f64]) -> Vec<f64> {
    let n = a.len();
    let mut d = vec![0.0; n + 1];
    for k in (1..n).rev() {
        d[k - 1] = d[k + 1] + 2.0 * k as f64 * a[k];
    }
    d[0] *= 0.5;
    d.truncate(n - 1);
    d
}

/// Sum of the Chebyshev series `c` (full-weight c₀) at `t` (Clenshaw).
fn cheb_sum(c: &[f64], t: f64) -> f64 {
    let t2 = t + t;
    let (mut b1, mut b2) = (0.0, 0.0);
    for &ck in c.iter().skip(1).rev() {
        let b0 = ck + t2 * b1 - b2;
        b2 = b1;
        b1 = b0;
    }
    c.first().map_or(0.0, |&c0| c0 + t * b1 - b2)
}

/// The power-series coefficients m (f(t) = Σ m_j t^j) of the Chebyshev series `c`.
/// The integer coefficients of T_k are exact in f64 at these degrees; each m_j is summed with
/// Neumaier's compensation.
fn cheb_to_power(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    // T_k's coefficients by T_{k+1} = 2t T_k − T_{k−1}
    let mut t: Vec<Vec<f64>> = Vec::with_capacity(n);
    for k in 0..n {
        t.push(match k {
            0 => vec![1.0],
            1 => vec![0.0, 1.0],
            _ => (0..=k)
                .map(|j| {
                    let up = if j > 0 {
                        2.0 * t[k - 1].get(j - 1).copied().unwrap_or(0.0)
                    } else {
                        0.0
                    };
                    up - t[k - 2].get(j).copied().unwrap_or(0.0)
                })
                .collect(),
        });
    }
    (0..n)
        .map(|j| {
            let (mut sum, mut carry) = (0.0f64, 0.0f64);
            for (ck, tk) in c.iter().zip(&t) {
                let x = ck * tk.get(j).copied().unwrap_or(0.0);
                let s = sum + x;
                carry += if sum.abs() >= x.abs() {
                    (sum - s) + x
                } else {
                    (x - s) + sum
                };
                sum = s;
            }
            sum + carry
        })
        .collect()
}

/// The power series of the derivative d/dt of the power series `m` (one term fewer).
fn power_derivative(m: &[f64]) -> Vec<f64> {
    m.iter()
        .enumerate()
        .skip(1)
        .map(|(j, mj)| j as f64 * mj)
        .collect()
}

/// First-kind Chebyshev node j of n on [−1, 1].
fn cheb_node(j: usize, n: usize) -> f64 {
    (std::f64::consts::PI * (j as f64 + 0.5) / n as f64).cos()
}

/// u at the local variable `t` of sub-interval `k` of octave `o` (t ∈ [−1, 1] spans the
/// sub-interval; the affine map is used beyond it too): v = 1 − u = (1 + frac) 2^-(o+1) with
/// frac = (k + (t + 1)/2) / PER_OCTAVE the fraction of the octave.
fn node_u(o: usize, k: usize, t: f64) -> f64 {
    let frac = (k as f64 + 0.5 * (t + 1.0)) / PER_OCTAVE as f64;
    1.0 - (1.0 + frac) * 0.5f64.powi(o as i32 + 1)
}

/// Exact shape at deflection 0 ≤ u ≤ 0.99.
fn exact_at(u: f64) -> io::Result<exact::Elastica> {
    exact::from_deflection(u)
        .ok_or_else(|| io::Error::other(format!("exact elastica failed at u = {u}")))
}

/// g(u) = p (1 − u)² / u of the exact elastica for any u in (−1, 0.99]: p is odd, so g is
/// analytic through u = 0, where it is 3.
fn g_exact(u: f64) -> io::Result<f64> {
    if u == 0.0 {
        return Ok(3.0);
    }
    let p = exact_at(u.abs())?.p.copysign(u);
    Ok(p * (1.0 - u) * (1.0 - u) / u)
}

/// Chebyshev series (in the sub-interval's t) of d²g/dt², d³g/dt³ and d⁴g/dt⁴ on sub-interval
/// `k` of octave `o`: least-squares series of g in s = t / DERIV_WIDEN on the widened window,
/// differentiated by the recurrence, each derivative interpolated at DERIV_LEN nodes of t.
fn high_derivative_series(o: usize, k: usize) -> io::Result<[Vec<f64>; 3]> {
    let mut g = Vec::with_capacity(DERIV_NODES);
    for j in 0..DERIV_NODES {
        g.push(g_exact(node_u(
            o,
            k,
            DERIV_WIDEN * cheb_node(j, DERIV_NODES),
        ))?);
    }
    let mut d = cheb_coefficients(&g);
    d.truncate(DERIV_TERMS);
    d = cheb_derivative(&d); // dg/ds
    let mut out: [Vec<f64>; 3] = Default::default();
    for (m, series) in out.iter_mut().enumerate() {
        d = cheb_derivative(&d); // d^(m+2) g / ds^(m+2)
        let order = m as i32 + 2;
        // d/dt = (1 / DERIV_WIDEN) d/ds
        let values: Vec<f64> = (0..DERIV_LEN)
            .map(|j| cheb_sum(&d, cheb_node(j, DERIV_LEN) / DERIV_WIDEN) / DERIV_WIDEN.powi(order))
            .collect();
        *series = cheb_coefficients(&values);
    }
    Ok(out)
}

/// Appends `const NAME: [[f64; cols]; rows] = [...];` to `out`.
fn write_array(out: &mut String, doc: &str, name: &str, rows: &[Vec<f64>]) -> io::Result<()> {
    let cols = rows.first().map_or(0, Vec::len);
    let fmt_err = |_| io::Error::other("formatting failed");
    writeln!(out, "/// {doc}").map_err(fmt_err)?;
    writeln!(out, "const {name}: [[f64; {cols}]; {}] = [", rows.len()).map_err(fmt_err)?;
    for row in rows {
        out.push_str("    [");
        for (j, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(io::Error::other(format!(
                    "non-finite coefficient in {name}"
                )));
            }
            if j > 0 {
                out.push_str(", ");
            }
            // `{:?}` prints the shortest string that round-trips, with a decimal point or exponent.
            write!(out, "{v:?}").map_err(fmt_err)?;
        }
        out.push_str("],\n");
    }
    out.push_str("];\n");
    Ok(())
}

/// Per sub-interval, `terms` rows holding coefficient k of each series of `series` side by side
/// (0 beyond a series' length).
fn interleave(series: &[Vec<Vec<f64>>], terms: usize) -> Vec<Vec<Vec<f64>>> {
    let intervals = series.first().map_or(0, Vec::len);
    (0..intervals)
        .map(|i| {
            (0..terms)
                .map(|k| {
                    series
                        .iter()
                        .map(|rows| rows[i].get(k).copied().unwrap_or(0.0))
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// Appends `const NAME: [[[f64; lanes]; terms]; rows] = [...];` to `out`.
fn write_lanes(out: &mut String, doc: &str, name: &str, rows: &[Vec<Vec<f64>>]) -> io::Result<()> {
    let terms = rows.first().map_or(0, Vec::len);
    let lanes = rows.first().and_then(|r| r.first()).map_or(0, Vec::len);
    let fmt_err = |_| io::Error::other("formatting failed");
    writeln!(out, "/// {doc}").map_err(fmt_err)?;
    writeln!(
        out,
        "const {name}: [[[f64; {lanes}]; {terms}]; {}] = [",
        rows.len()
    )
    .map_err(fmt_err)?;
    for row in rows {
        out.push_str("    [\n");
        for c in row {
            if c.len() != lanes || c.iter().any(|v| !v.is_finite()) {
                return Err(io::Error::other(format!("bad coefficient in {name}")));
            }
            let text: Vec<String> = c.iter().map(|v| format!("{v:?}")).collect();
            writeln!(out, "        [{}],", text.join(", ")).map_err(fmt_err)?;
        }
        out.push_str("    ],\n");
    }
    out.push_str("];\n");
    Ok(())
}

/// Builds the table source text.
pub fn table_source() -> io::Result<String> {
    if (0.5f64).powi(OCTAVES as i32) >= 1.0 - U_MAX {
        return Err(io::Error::other("too few octaves for U_MAX"));
    }
    // the widened window of the last octave must stay within the direct solver's range
    let top = node_u(OCTAVES - 1, 0, -DERIV_WIDEN);
    if !(TERMS >= 2 && DERIV_TERMS >= 5 && DERIV_NODES >= DERIV_TERMS && top < 0.99) {
        return Err(io::Error::other("bad table parameters"));
    }
    let intervals = OCTAVES * PER_OCTAVE;
    let mut g_rows = Vec::with_capacity(intervals);
    let mut dg_rows = Vec::with_capacity(intervals);
    let mut high_rows: [Vec<Vec<f64>>; 3] = Default::default();
    let mut h_rows = Vec::with_capacity(intervals);
    for i in 0..intervals {
        let (o, k) = (i / PER_OCTAVE, i % PER_OCTAVE);
        let mut g = Vec::with_capacity(TERMS);
        let mut hw = Vec::with_capacity(TERMS);
        for j in 0..TERMS {
            let u = node_u(o, k, cheb_node(j, TERMS));
            let e = exact_at(u)?;
            g.push(e.p * (1.0 - u) * (1.0 - u) / u);
            hw.push(e.w / (u * u));
        }
        let gp = cheb_to_power(&cheb_coefficients(&g));
        dg_rows.push(power_derivative(&gp));
        g_rows.push(gp);
        h_rows.push(cheb_to_power(&cheb_coefficients(&hw)));
        for (rows, series) in high_rows.iter_mut().zip(high_derivative_series(o, k)?) {
            rows.push(cheb_to_power(&series));
        }
    }
    let mut out = String::new();
    out.push_str("// Generated by build_support/elastica_table.rs: do not edit.\n");
    out.push_str("/// Upper end of the tabulated range of u = δy/L [1].\n");
    out.push_str(&format!("pub const U_MAX: f64 = {U_MAX:?};\n"));
    out.push_str("/// Number of binary octaves of v = 1 − u in the table.\n");
    out.push_str(&format!("const TABLE_OCTAVES: usize = {OCTAVES};\n"));
    out.push_str("/// Equal sub-intervals per octave.\n");
    out.push_str(&format!("const TABLE_PER_OCTAVE: usize = {PER_OCTAVE};\n"));
    write_array(
        &mut out,
        "Power series in the local t ∈ [−1, 1] of g(u) = p (1 − u)² / u per sub-interval \
         (octave-major), from its Chebyshev interpolant.",
        "G_POLY",
        &g_rows,
    )?;
    write_array(
        &mut out,
        "Power series of dg/dt, the derivative of G_POLY's.",
        "DG_POLY",
        &dg_rows,
    )?;
    // coefficient k of the three higher series side by side, summed in lockstep
    write_lanes(
        &mut out,
        &format!(
            "Power series per sub-interval, coefficient k of d²g/dt², d³g/dt³ and d⁴g/dt⁴ side \
             by side, from the {DERIV_TERMS}-term least-squares series of g on a window \
             {DERIV_WIDEN} sub-intervals wide."
        ),
        "DJET_POLY",
        &interleave(&high_rows, DERIV_LEN),
    )?;
    write_array(
        &mut out,
        "Power series of h(u) = w / u² per sub-interval, from its Chebyshev interpolant.",
        "H_POLY",
        &h_rows,
    )?;
    Ok(out)
}

/// Writes `elastica_table.rs` into `out_dir` (call from build.rs with `OUT_DIR`).
pub fn write_table(out_dir: &Path) -> io::Result<()> {
    let src = table_source()?;
    std::fs::write(out_dir.join("elastica_table.rs"), src)
}
