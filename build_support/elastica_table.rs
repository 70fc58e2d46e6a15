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
//! Alongside g come the Chebyshev series of its derivatives dg/dt, d²g/dt², d³g/dt³ and
//! d⁴g/dt⁴ (t ∈ [−1, 1] the local variable of each sub-interval), obtained from g's
//! coefficients by the standard derivative recurrence, one order at a time: they are the exact
//! derivatives of the tabulated polynomial, so the evaluator's p(u) and its derivatives are one
//! consistent function on each sub-interval (what a Taylor-series integrator needs).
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

/// Builds the table source text.
pub fn table_source() -> io::Result<String> {
    if (0.5f64).powi(OCTAVES as i32) >= 1.0 - U_MAX {
        return Err(io::Error::other("too few octaves for U_MAX"));
    }
    let intervals = OCTAVES * PER_OCTAVE;
    let mut g_rows = Vec::with_capacity(intervals);
    // dg/dt, d²g/dt², d³g/dt³, d⁴g/dt⁴ per sub-interval
    let mut dg_rows: [Vec<Vec<f64>>; 4] = std::array::from_fn(|_| Vec::with_capacity(intervals));
    let mut h_rows = Vec::with_capacity(intervals);
    for i in 0..intervals {
        let (o, k) = (i / PER_OCTAVE, i % PER_OCTAVE);
        let mut g = Vec::with_capacity(TERMS);
        let mut hw = Vec::with_capacity(TERMS);
        for j in 0..TERMS {
            let t = (std::f64::consts::PI * (j as f64 + 0.5) / TERMS as f64).cos();
            // local t ∈ [−1, 1] ↔ fraction of the octave, v = (1 + frac) 2^-(o+1)
            let frac = (k as f64 + 0.5 * (t + 1.0)) / PER_OCTAVE as f64;
            let u = 1.0 - (1.0 + frac) * 0.5f64.powi(o as i32 + 1);
            let e = exact::from_deflection(u)
                .ok_or_else(|| io::Error::other(format!("exact elastica failed at u = {u}")))?;
            g.push(e.p * (1.0 - u) * (1.0 - u) / u);
            hw.push(e.w / (u * u));
        }
        let gc = cheb_coefficients(&g);
        let mut d = gc.clone();
        for rows in dg_rows.iter_mut() {
            d = cheb_derivative(&d);
            rows.push(d.clone());
        }
        g_rows.push(gc);
        h_rows.push(cheb_coefficients(&hw));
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
        "Chebyshev coefficients of g(u) = p (1 − u)² / u per sub-interval (octave-major).",
        "G_CHEB",
        &g_rows,
    )?;
    let names = ["DG_CHEB", "D2G_CHEB", "D3G_CHEB", "D4G_CHEB"];
    let docs = [
        "Chebyshev coefficients of dg/dt (t the local variable in [−1, 1]).",
        "Chebyshev coefficients of d²g/dt² (derivative recurrence on DG_CHEB).",
        "Chebyshev coefficients of d³g/dt³ (derivative recurrence on D2G_CHEB).",
        "Chebyshev coefficients of d⁴g/dt⁴ (derivative recurrence on D3G_CHEB).",
    ];
    for ((rows, name), doc) in dg_rows.iter().zip(names).zip(docs) {
        write_array(&mut out, doc, name, rows)?;
    }
    write_array(
        &mut out,
        "Chebyshev coefficients of h(u) = w / u² per sub-interval.",
        "H_CHEB",
        &h_rows,
    )?;
    Ok(out)
}

/// Writes `elastica_table.rs` into `out_dir` (call from build.rs with `OUT_DIR`).
pub fn write_table(out_dir: &Path) -> io::Result<()> {
    let src = table_source()?;
    std::fs::write(out_dir.join("elastica_table.rs"), src)
}
