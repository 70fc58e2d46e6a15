//! Timing of the elastica evaluators and the suspension force (a `harness = false` bench:
//! `cargo bench --bench elastica` prints ns per call, median of several runs).
//!
//! The fast table is generated at compile time (build_support/elastica_table.rs), so it costs
//! nothing at run time; the equivalent run-time cost (the exact inversions at its nodes) is
//! printed for reference.

use compliant_physics::physics::elastica;
use compliant_physics::physics::suspension::{StiffnessModel, Suspension};
use compliant_physics::physics::{SpringForce, SpringJet};
use std::hint::black_box;
use std::time::Instant;

/// Runs `f` over `inputs` `reps` times per run, returns the median ns per call over `runs`.
fn time_per_call(inputs: &[f64], reps: usize, runs: usize, f: impl Fn(f64) -> f64) -> f64 {
    let mut samples: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            let mut acc = 0.0;
            for _ in 0..reps {
                for &x in inputs {
                    acc += f(black_box(x));
                }
            }
            black_box(acc);
            start.elapsed().as_secs_f64() * 1e9 / (reps * inputs.len()) as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[runs / 2]
}

/// Like [`time_per_call`], but each input depends on the previous result (`x + 0 · r`, which
/// the compiler cannot fold), so calls cannot overlap: the latency an integrator sees when
/// every step needs the previous one.
fn time_chained(inputs: &[f64], reps: usize, runs: usize, f: impl Fn(f64) -> f64) -> f64 {
    let mut samples: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            let mut last = 0.0;
            for _ in 0..reps {
                for &x in inputs {
                    last = f(black_box(x) + 0.0 * last);
                }
            }
            black_box(last);
            start.elapsed().as_secs_f64() * 1e9 / (reps * inputs.len()) as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[runs / 2]
}

/// Sum of a jet (one number that depends on all five entries).
fn jet_sum(j: [f64; 5]) -> f64 {
    j.iter().sum()
}

/// `n` pseudo-random points in [0, top] (fixed LCG, so runs are comparable).
fn points(n: usize, top: f64) -> Vec<f64> {
    let mut s: u64 = 0x2545_f491_4f6c_dd1d;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * top
        })
        .collect()
}

fn main() {
    let runs = 9;
    let us = points(1024, elastica::U_MAX);
    let reps_fast = 2000;

    println!("elastica table: generated at compile time (build.rs), 0 ns at run time");
    let nodes = points(200, elastica::U_MAX);
    let start = Instant::now();
    for &u in &nodes {
        black_box(elastica::solve_deflection(black_box(u)).ok());
    }
    println!(
        "  (for reference: its 200 exact node inversions would take {:.3} ms at run time)",
        start.elapsed().as_secs_f64() * 1e3
    );

    // Accuracy of the table against the direct solution on a dense grid, ends included.
    let grid = 20_000;
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..=grid {
        let u = elastica::U_MAX * k as f64 / grid as f64;
        if let (Ok(fast), Ok(direct)) = (elastica::p_of_u(u), elastica::solve_deflection(u))
            && direct.p > 0.0
        {
            let rel = (fast - direct.p).abs() / direct.p;
            if rel > worst.0 {
                worst = (rel, u);
            }
        }
    }
    println!(
        "fast p(u) vs direct: max relative error {:.2e} (at u = {:.4}) over {} points of [0, {}]",
        worst.0,
        worst.1,
        grid + 1,
        elastica::U_MAX
    );

    let fast_p = time_per_call(&us, reps_fast, runs, |u| elastica::p_of_u(u).unwrap_or(0.0));
    let fast_ps = time_per_call(&us, reps_fast, runs, |u| {
        elastica::p_and_slope(u).map_or(0.0, |(p, d)| p + d)
    });
    let fast_w = time_per_call(&us, reps_fast, runs, |u| elastica::w_of_u(u).unwrap_or(0.0));
    let fast_jet = time_per_call(&us, reps_fast, runs, |u| {
        elastica::p_jet(u).map_or(0.0, jet_sum)
    });
    let direct_inv = time_per_call(&us, 5, runs, |u| {
        elastica::solve_deflection(u).map_or(0.0, |e| e.p)
    });
    let loads = points(1024, 140.0);
    let direct_load = time_per_call(&loads, 5, runs, |p| {
        elastica::solve_load(p).map_or(0.0, |e| e.u)
    });
    println!("fast p(u)                    {fast_p:7.2} ns/call");
    println!("fast p(u), dp/du             {fast_ps:7.2} ns/call");
    println!("fast w(u)                    {fast_w:7.2} ns/call");
    println!(
        "fast p(u) and 4 derivatives  {fast_jet:7.2} ns/call  = {:.2} x fast p(u)",
        fast_jet / fast_p
    );
    println!(
        "direct p(u) (root finding)   {direct_inv:7.1} ns/call  = {:.0} x fast p(u)",
        direct_inv / fast_p
    );
    println!(
        "direct u(p), w(p), phi0(p)   {direct_load:7.1} ns/call  = {:.0} x fast p(u)",
        direct_load / fast_p
    );

    for model in [
        StiffnessModel::Exact,
        StiffnessModel::RationalFit,
        StiffnessModel::Linear,
    ] {
        let s = match Suspension::new(1.4e11, 7.1458e-24, 125e-6, 3e-6, 4, 8, model) {
            Ok(s) => s,
            Err(e) => {
                println!("cannot build the suspension: {e}");
                return;
            }
        };
        let xs: Vec<f64> = points(1024, 2.0 * s.x_limit())
            .into_iter()
            .map(|x| x - s.x_limit())
            .collect();
        let f = time_per_call(&xs, reps_fast, runs, |x| s.spring_force(x).unwrap_or(0.0));
        let fs = time_per_call(&xs, reps_fast, runs, |x| {
            s.spring_force_and_slope(x).map_or(0.0, |(f, d)| f + d)
        });
        let st = time_per_call(&xs, reps_fast, runs, |x| s.stress(x).unwrap_or(0.0));
        let jet = time_per_call(&xs, reps_fast, runs, |x| {
            s.spring_jet(x).map_or(0.0, jet_sum)
        });
        let f_chain = time_chained(&xs, reps_fast, runs, |x| s.spring_force(x).unwrap_or(0.0));
        let jet_chain = time_chained(&xs, reps_fast, runs, |x| {
            s.spring_jet(x).map_or(0.0, jet_sum)
        });
        let name = format!("{model:?}");
        println!(
            "Suspension {name:<12} spring_force {f:6.2} ns, spring_force_and_slope {fs:6.2} ns, stress {st:6.2} ns"
        );
        println!(
            "Suspension {name:<12} spring_jet   {jet:6.2} ns/call = {:.2} x spring_force; \
             chained (latency): spring_jet {jet_chain:6.2} ns = {:.2} x spring_force {f_chain:6.2} ns",
            jet / f,
            jet_chain / f_chain
        );
    }
}
