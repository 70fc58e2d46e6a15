//! The co-simulation benchmarks (a `harness = false` bench; `scripts/bench.sh` runs it and the
//! plot). Every figure is a ratio or a time measured in this same run, on the same machine load:
//!
//! 1. instantiate + initialize of each FMU through the real shared library;
//! 2. the plant's `fmi2DoStep` at h = 50 ns and 1 µs for each stiffness model, with F changed
//!    before every step as in a loop (and the same steps on the model code without FMI);
//! 3. the closed loop of case2 through the native master against the monolithic floor (the
//!    same model code through its `Model` trait, no FMI, no shared library);
//! 4. the same closed loop in Python/scipy (`native/baseline/scipy_loop.py`), with its accuracy
//!    and the FMU's against a tight-tolerance reference;
//! 5. the Python reference master (`cosim.master`, on fmpy): its wall time and the share of it
//!    spent inside the FMUs;
//! 6. wall time against the number of steps (CSV for `native/baseline/plot_walltime.py`).
//!
//! Usage: `cargo bench -p cosim-native --bench loop -- [--quick] [--only LIST] [--out DIR]`
//! with LIST a comma list of init, dostep, loop, scipy, fmpy, walltime.

mod floor;

use cosim_native::case::Case;
use cosim_native::master::{self, Experiment};
use cosim_native::record::Record;
use cosim_native::slave::Fmu;
use floor::models::{self, ByReference, Model, Plant, plant_vr};
use serde_json::Value;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// One line of the final table.
struct Figure {
    what: String,
    value: String,
    goal: String,
    /// None: no goal.
    met: Option<bool>,
}

struct Bench {
    root: PathBuf,
    out: PathBuf,
    quick: bool,
    only: Option<Vec<String>>,
    figures: Vec<Figure>,
    plant: Fmu,
    controller: Fmu,
    case2: Case,
    /// Median loop time of the native master on case2 [s] (set by the closed-loop section).
    native_loop: Option<f64>,
    native_wall: Option<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn ns(seconds: f64) -> String {
    format!("{:.1} ns", seconds * 1e9)
}

fn ms(seconds: f64) -> String {
    format!("{:.3} ms", seconds * 1e3)
}

impl Bench {
    fn wants(&self, section: &str) -> bool {
        self.only
            .as_ref()
            .is_none_or(|l| l.iter().any(|s| s == section))
    }

    fn figure(&mut self, what: &str, value: String, goal: &str, met: Option<bool>) {
        println!("  {what}: {value}");
        self.figures.push(Figure {
            what: what.to_string(),
            value,
            goal: goal.to_string(),
            met,
        });
    }

    fn python(&self) -> PathBuf {
        let venv = self.root.join(".venv/bin/python");
        if venv.exists() {
            venv
        } else {
            "python3".into()
        }
    }

    /// Runs a Python script of this workspace and parses the JSON its last stdout line holds.
    fn python_json(&self, args: &[&str]) -> Result<Value, String> {
        let out = Command::new(self.python())
            .args(args)
            .current_dir(&self.root)
            .env("PYTHONPATH", &self.root)
            .output()
            .map_err(|e| format!("cannot run python: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "{args:?} failed: {}",
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let stdout = String::from_utf8_lossy(&out.stdout);
        let last = stdout.lines().last().unwrap_or("");
        serde_json::from_str(last).map_err(|e| format!("{args:?}: no JSON result ({e}): {stdout}"))
    }

    fn experiment(&self, case: &Case) -> Experiment {
        let plan = master::plan(case, &self.plant, &self.controller).expect("case2 resolves");
        plan.experiment(plan.stop_time.expect("case2 sets its stop time"))
            .expect("case2 is a whole number of steps")
    }

    // ---------------------------------------------------------------------------------------
    // 1. instantiate + initialize

    fn init(&mut self) {
        println!("\n[1] instantiate + initialize (case2 parameters; median of the runs)");
        let runs = if self.quick { 7 } else { 25 };
        let loads: Vec<f64> = (0..3)
            .map(|_| {
                let t = Instant::now();
                black_box(Fmu::load(&self.controller.path).expect("load"));
                t.elapsed().as_secs_f64()
            })
            .collect();
        println!(
            "  unpack + read the model description (fmi::import::from_path, the controller FMU): {}",
            ms(median(loads))
        );
        for which in ["plant", "controller"] {
            let (fmu, params) = if which == "plant" {
                (&self.plant, &self.case2.plant)
            } else {
                (&self.controller, &self.case2.controller)
            };
            let mut inst = Vec::new();
            let mut init = Vec::new();
            let mut first = None;
            for _ in 0..runs {
                let t = Instant::now();
                let mut s = fmu.instantiate(which).expect("instantiate");
                let t1 = t.elapsed().as_secs_f64();
                s.set_all(params).expect("parameters");
                s.setup_experiment(None, 0.0, Some(1.5e-4)).expect("setup");
                s.enter_initialization_mode().expect("enter");
                s.exit_initialization_mode().expect("exit");
                let t2 = t.elapsed().as_secs_f64();
                drop(s);
                first.get_or_insert(t2);
                inst.push(t1);
                init.push(t2 - t1);
            }
            let (i, z) = (median(inst), median(init));
            println!(
                "  {which}: fmi2Instantiate incl. loading the .so {}, parameters + setup + enter + exit {} (first run in this process: {})",
                ms(i),
                ms(z),
                ms(first.unwrap_or(f64::NAN))
            );
            self.figure(
                &format!("{which} instantiate + initialize"),
                ms(i + z),
                "<= 1 ms",
                Some(i + z <= 1e-3),
            );
        }
    }

    // ---------------------------------------------------------------------------------------
    // 2. the plant's fmi2DoStep

    /// F [N] at step k: a raised cosine of 0.4 mN over 40 µs (x swings through 0 .. ~130 µm,
    /// u up to 0.26: the nonlinear part of the suspension), a new value every step.
    fn forces(h: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let t = k as f64 * h;
                0.2e-3 * (1.0 - (std::f64::consts::TAU * t / 40e-6).cos())
            })
            .collect()
    }

    fn dostep(&mut self) {
        println!(
            "\n[2] the plant's fmi2DoStep through the .so, F set before every step (median of 5 runs)"
        );
        let f_vr = self.plant.real_vrs(&["F"]).expect("F");
        let outputs = &cosim_native::contract::contract().plant_outputs;
        let names: Vec<&str> = outputs.iter().map(String::as_str).collect();
        let out_vrs = self.plant.real_vrs(&names).expect("outputs");
        for model in [1, 2, 3] {
            let label = ["exact", "rational_fit", "linear"][model - 1];
            for h in [50e-9, 1e-6] {
                let n = match (h < 1e-7, self.quick) {
                    (true, false) => 20_000,
                    (true, true) => 4_000,
                    (false, false) => 2_000,
                    (false, true) => 400,
                };
                let runs = 5;
                let f = Self::forces(h, n * runs);
                let mut params = self.case2.plant.clone();
                params.insert("stiffness_model".into(), Value::from(model));
                let mut s = self.plant.instantiate("plant").expect("instantiate");
                s.set_all(&params).expect("parameters");
                s.setup_experiment(None, 0.0, None).expect("setup");
                s.enter_initialization_mode().expect("enter");
                s.exit_initialization_mode().expect("exit");
                let mut step = Vec::new();
                let mut set = Vec::new();
                let mut full = Vec::new();
                let mut out = vec![0.0; out_vrs.len()];
                let mut t = 0.0;
                let mut k = 0;
                for _ in 0..runs {
                    let t0 = Instant::now();
                    for _ in 0..n {
                        s.set_reals(&f_vr, &f[k..k + 1]).expect("SetReal");
                        s.do_step(t, h).expect("DoStep");
                        k += 1;
                        t = k as f64 * h;
                    }
                    step.push(t0.elapsed().as_secs_f64() / n as f64);
                    let t1 = Instant::now();
                    for j in 0..n {
                        s.set_reals(&f_vr, &f[j..j + 1]).expect("SetReal");
                    }
                    set.push(t1.elapsed().as_secs_f64() / n as f64);
                }
                // The plant's share of a loop step: its outputs read, F set, one step.
                for _ in 0..runs {
                    let t0 = Instant::now();
                    for _ in 0..n {
                        s.get_reals(&out_vrs, &mut out).expect("GetReal");
                        s.set_reals(&f_vr, &f[k % f.len()..k % f.len() + 1])
                            .expect("SetReal");
                        s.do_step(t, h).expect("DoStep");
                        k += 1;
                        t = k as f64 * h;
                    }
                    full.push(t0.elapsed().as_secs_f64() / n as f64);
                }
                black_box(out);
                drop(s);
                let direct = Self::direct_steps(&self.case2, model as i32, h, &f, runs, n);
                let (step, set, full) = (median(step), median(set), median(full));
                let do_step = step - set;
                println!(
                    "  {label:12} h = {:>5}: SetReal(F) + DoStep {}, SetReal alone {}, so DoStep {}; \
                     with GetReal(6 outputs) {}; same steps on the model without FMI {} \
                     ({:.2} RHS evaluations per step)",
                    if h < 1e-7 { "50 ns" } else { "1 us" },
                    ns(step),
                    ns(set),
                    ns(do_step),
                    ns(full),
                    ns(direct.0),
                    direct.1
                );
                let goal = if h < 1e-7 { "<= 100 ns" } else { "" };
                let met = (h < 1e-7).then_some(do_step <= 100e-9);
                self.figure(
                    &format!(
                        "plant fmi2DoStep, {label}, h = {}",
                        if h < 1e-7 { "50 ns" } else { "1 us" }
                    ),
                    ns(do_step),
                    goal,
                    met,
                );
            }
        }
    }

    /// (seconds per set_real + do_step, RHS evaluations per step) on the model itself.
    fn direct_steps(
        case: &Case,
        model: i32,
        h: f64,
        f: &[f64],
        runs: usize,
        n: usize,
    ) -> (f64, f64) {
        let mut p = Plant::new();
        for (name, value) in &case.plant {
            let var = models::named(Plant::VARIABLES, name).expect("a plant variable");
            p.set_real(var.vr, value.as_f64().expect("a Real"))
                .expect("set");
        }
        p.set_integer(plant_vr::stiffness_model, model)
            .expect("model");
        p.enter_initialization(models::Experiment {
            tolerance: Plant::DEFAULT_TOLERANCE,
            start_time: 0.0,
        })
        .expect("enter");
        p.exit_initialization().expect("exit");
        let mut warnings = Vec::new();
        let mut times = Vec::new();
        let mut k = 0;
        let evaluations0 = p.work.evaluations;
        for _ in 0..runs {
            let t0 = Instant::now();
            for _ in 0..n {
                p.set_real(plant_vr::F, f[k]).expect("F");
                warnings.clear();
                p.do_step(k as f64 * h, h, &mut warnings).expect("step");
                k += 1;
            }
            times.push(t0.elapsed().as_secs_f64() / n as f64);
        }
        let per_step = (p.work.evaluations - evaluations0) as f64 / k as f64;
        (median(times), per_step)
    }

    // ---------------------------------------------------------------------------------------
    // 3. the closed loop: native master against the monolithic floor

    fn closed_loop(&mut self) {
        println!(
            "\n[3] case2 closed loop (7500 steps of 20 ns), native master vs the monolithic floor"
        );
        let runs = if self.quick { 5 } else { 11 };
        let ex = self.experiment(&self.case2);
        let mut native = Vec::new();
        let mut native_wall = Vec::new();
        let mut floor = Vec::new();
        let mut same = true;
        for _ in 0..runs {
            let r = master::run_loaded(&self.case2, &self.plant, &self.controller).expect("run");
            assert!(r.ok(), "{}", r.summary());
            let m = floor::run(&self.case2, &ex).expect("floor");
            same &= r.samples().len() == m.samples().len()
                && r.samples()
                    .iter()
                    .zip(m.samples())
                    .all(|(x, y)| x.to_bits() == y.to_bits());
            native.push(r.loop_time);
            native_wall.push(r.wall_time);
            floor.push(m.loop_time);
        }
        let (n, w, f) = (median(native), median(native_wall), median(floor));
        let steps = ex.steps as f64;
        println!(
            "  native master: loop {} ({} per step), instantiate..free {}; floor: loop {} ({} per step); \
             samples bit-identical: {}",
            ms(n),
            ns(n / steps),
            ms(w),
            ms(f),
            ns(f / steps),
            if same { "yes" } else { "NO" }
        );
        self.native_loop = Some(n);
        self.native_wall = Some(w);
        self.figure(
            "case2 native master loop / monolithic floor",
            format!("{:.3}x ({} vs {})", n / f, ms(n), ms(f)),
            "<= 1.3x",
            Some(n / f <= 1.3 && same),
        );
    }

    fn native_loop(&mut self) -> (f64, f64) {
        if self.native_loop.is_none() {
            let runs = 5;
            let (mut l, mut w) = (Vec::new(), Vec::new());
            for _ in 0..runs {
                let r =
                    master::run_loaded(&self.case2, &self.plant, &self.controller).expect("run");
                l.push(r.loop_time);
                w.push(r.wall_time);
            }
            self.native_loop = Some(median(l));
            self.native_wall = Some(median(w));
        }
        (
            self.native_loop.unwrap_or(f64::NAN),
            self.native_wall.unwrap_or(f64::NAN),
        )
    }

    fn write(&self, record: &Record, name: &str) -> PathBuf {
        let path = self.out.join(name);
        let file = std::fs::File::create(&path).expect("create CSV");
        record.write_csv(file).expect("write CSV");
        path
    }

    // ---------------------------------------------------------------------------------------
    // 4. scipy

    fn scipy(&mut self) {
        println!(
            "\n[4] case2 in Python/scipy (native/baseline/scipy_loop.py) vs the native master"
        );
        let (native, _) = self.native_loop();
        let r = master::run_loaded(&self.case2, &self.plant, &self.controller).expect("run");
        let fmu_csv = self.write(&r, "case2_native.csv");
        let mut tight = self.case2.clone();
        tight.tolerance = Some(1e-12);
        let reference = master::run_loaded(&tight, &self.plant, &self.controller).expect("run");
        let ref_csv = self.write(&reference, "case2_reference_tol1e-12.csv");
        let case_path = self.root.join("cases/case2.json");
        let script = self.root.join("native/baseline/scipy_loop.py");
        let args = [
            script.to_str().unwrap_or_default(),
            case_path.to_str().unwrap_or_default(),
            "--fmu",
            fmu_csv.to_str().unwrap_or_default(),
            "--reference",
            ref_csv.to_str().unwrap_or_default(),
            "--json",
        ];
        let result = self.python_json(&args);
        let mut call_args = args.to_vec();
        call_args.push("--spline-call");
        let spline_call = self.python_json(&call_args);
        match result {
            Ok(v) => {
                let get = |k: &str| v.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
                let scipy_loop = get("loop_time");
                println!(
                    "  scipy: loop {:.3} s ({} RHS evaluations, rtol {:e}), table built in {:.3} s \
                     (max relative error of p(u) {:.1e}); native master loop {}",
                    scipy_loop,
                    get("rhs_evaluations"),
                    get("rtol"),
                    get("table_time"),
                    get("table_max_rel_error"),
                    ms(native)
                );
                println!(
                    "  error against the tol-1e-12 reference: x {:.2e} (FMU {:.2e}) of the peak, \
                     e_theta {:.2e} deg (FMU {:.2e} deg), F {:.2e} (FMU {:.2e}) of the peak",
                    get("scipy_x_error"),
                    get("fmu_x_error"),
                    get("scipy_e_theta_error_deg"),
                    get("fmu_e_theta_error_deg"),
                    get("scipy_f_error"),
                    get("fmu_f_error")
                );
                // Equal or better, where "equal" allows for the round-off floor both sit on when
                // the integrators are exact to working precision (1e-12 of the peak, 1e-9 deg).
                let as_accurate = get("scipy_x_error") <= get("fmu_x_error").max(1e-12)
                    && get("scipy_e_theta_error_deg") <= get("fmu_e_theta_error_deg").max(1e-9);
                self.figure(
                    "scipy accuracy vs FMU (x, e_theta vs tol-1e-12 reference)",
                    format!(
                        "{:.1e} vs {:.1e}, {:.1e} vs {:.1e} deg",
                        get("scipy_x_error"),
                        get("fmu_x_error"),
                        get("scipy_e_theta_error_deg"),
                        get("fmu_e_theta_error_deg")
                    ),
                    "scipy <= FMU*",
                    Some(as_accurate),
                );
                self.figure(
                    "case2 scipy loop / native master loop",
                    format!(
                        "{:.0}x ({:.3} s vs {})",
                        scipy_loop / native,
                        scipy_loop,
                        ms(native)
                    ),
                    ">= 100x",
                    Some(scipy_loop / native >= 100.0),
                );
                if let Ok(c) = spline_call {
                    let t = c
                        .get("loop_time")
                        .and_then(Value::as_f64)
                        .unwrap_or(f64::NAN);
                    println!(
                        "  scipy with p(u) through the CubicSpline object's call: loop {t:.3} s = {:.0}x the native master",
                        t / native
                    );
                    self.figure(
                        "  same, p(u) by CubicSpline.__call__ (info)",
                        format!("{:.0}x ({t:.3} s)", t / native),
                        "",
                        None,
                    );
                }
            }
            Err(e) => println!("  scipy baseline not run: {e}"),
        }
    }

    // ---------------------------------------------------------------------------------------
    // 5. fmpy

    fn fmpy_runs(&self, steps: &[usize], repeat: usize) -> Result<Vec<Value>, String> {
        let script = self.root.join("native/baseline/fmpy_timing.py");
        let list = steps
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let case_path = self.root.join("cases/case2.json");
        let repeat = repeat.to_string();
        let v = self.python_json(&[
            script.to_str().unwrap_or_default(),
            case_path.to_str().unwrap_or_default(),
            "--steps",
            &list,
            "--repeat",
            &repeat,
        ])?;
        v.as_array()
            .cloned()
            .ok_or_else(|| "fmpy_timing.py: no list".to_string())
    }

    fn fmpy(&mut self) {
        println!("\n[5] case2 through the Python reference master (cosim.master on fmpy)");
        let (native, native_wall) = self.native_loop();
        match self.fmpy_runs(&[7500], if self.quick { 1 } else { 3 }) {
            Ok(runs) => {
                let get = |k: &str| {
                    runs.first()
                        .and_then(|r| r.get(k))
                        .and_then(Value::as_f64)
                        .unwrap_or(f64::NAN)
                };
                let (wall, lp, fmu) = (get("wall"), get("loop"), get("fmu"));
                println!(
                    "  fmpy master: wall {wall:.3} s, loop {lp:.3} s, inside FMI calls (its own timers, \
                     ctypes included) {fmu:.3} s = {:.0} % of the loop; the FMUs' own work (the native \
                     master's loop) {} = {:.1} % of the fmpy loop",
                    100.0 * fmu / lp,
                    ms(native),
                    100.0 * native / lp
                );
                self.figure(
                    "fmpy master wall time, case2",
                    format!(
                        "{wall:.3} s = {:.0}x the native master's {}",
                        wall / native_wall,
                        ms(native_wall)
                    ),
                    "",
                    None,
                );
                self.figure(
                    "fmpy master: share inside FMI calls / FMU arithmetic",
                    format!(
                        "{:.0} % / {:.1} % of its loop",
                        100.0 * fmu / lp,
                        100.0 * native / lp
                    ),
                    "",
                    None,
                );
            }
            Err(e) => println!("  fmpy master not run: {e}"),
        }
    }

    // ---------------------------------------------------------------------------------------
    // 6. wall time against steps

    fn walltime(&mut self) {
        println!("\n[6] wall time against the number of steps (case2, h = 20 ns)");
        let native_steps: &[usize] = if self.quick {
            &[1250, 5000, 10000, 20000]
        } else {
            &[1250, 2500, 5000, 7500, 10000, 20000, 40000]
        };
        let fmpy_steps: &[usize] = if self.quick {
            &[1250, 5000, 10000]
        } else {
            &[1250, 2500, 5000, 7500, 15000]
        };
        let mut rows = vec!["master,steps,wall_s,loop_s".to_string()];
        let mut points = Vec::new();
        for &n in native_steps {
            let mut case = self.case2.clone();
            case.stop_time = Some(n as f64 * 2e-8);
            let mut walls = Vec::new();
            let mut loops = Vec::new();
            for _ in 0..3 {
                let r = master::run_loaded(&case, &self.plant, &self.controller).expect("run");
                walls.push(r.wall_time);
                loops.push(r.loop_time);
            }
            let (w, l) = (median(walls), median(loops));
            rows.push(format!("native,{n},{w:e},{l:e}"));
            points.push((n as f64, w));
        }
        let (slope, intercept, worst) = linear_fit(&points);
        println!(
            "  native master: wall = {} + {} x steps; largest deviation from that line {:.1} %",
            ms(intercept),
            ns(slope),
            100.0 * worst
        );
        match self.fmpy_runs(fmpy_steps, 1) {
            Ok(runs) => {
                let mut pts = Vec::new();
                for r in runs {
                    let g = |k: &str| r.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
                    rows.push(format!(
                        "fmpy,{},{:e},{:e}",
                        g("steps") as usize,
                        g("wall"),
                        g("loop")
                    ));
                    pts.push((g("steps"), g("wall")));
                }
                let (slope, intercept, worst) = linear_fit(&pts);
                println!(
                    "  fmpy master:   wall = {} + {:.2} us x steps; largest deviation {:.1} %",
                    ms(intercept),
                    slope * 1e6,
                    100.0 * worst
                );
            }
            Err(e) => println!("  fmpy points not run: {e}"),
        }
        let path = self.out.join("walltime_vs_steps.csv");
        std::fs::write(&path, rows.join("\n") + "\n").expect("write CSV");
        println!("  wrote {}", path.display());
    }

    /// For a profiler (callgrind): only the plant's exact-model steps at h = 50 ns through the
    /// .so (`profile-dostep`) or on the model code in this binary (`profile-direct`, which has
    /// line information), or only case2 closed loops through the native master (`profile-loop`)
    /// or on the monolithic floor (`profile-floor`).
    fn profile(&mut self, what: &str) {
        if what == "profile-dostep" {
            let f_vr = self.plant.real_vrs(&["F"]).expect("F");
            let h = 50e-9;
            let f = Self::forces(h, 20_000);
            let mut s = self.plant.instantiate("plant").expect("instantiate");
            s.set_all(&self.case2.plant).expect("parameters");
            s.setup_experiment(None, 0.0, None).expect("setup");
            s.enter_initialization_mode().expect("enter");
            s.exit_initialization_mode().expect("exit");
            for (k, fk) in f.iter().enumerate() {
                s.set_reals(&f_vr, std::slice::from_ref(fk))
                    .expect("SetReal");
                s.do_step(k as f64 * h, h).expect("DoStep");
            }
        } else if what == "profile-direct" {
            let h = 50e-9;
            let f = Self::forces(h, 20_000);
            black_box(Self::direct_steps(&self.case2, 1, h, &f, 1, f.len()));
        } else if what == "profile-floor" {
            let ex = self.experiment(&self.case2);
            for _ in 0..3 {
                black_box(floor::run(&self.case2, &ex).expect("floor").len());
            }
        } else {
            for _ in 0..3 {
                let r =
                    master::run_loaded(&self.case2, &self.plant, &self.controller).expect("run");
                black_box(r.len());
            }
        }
        println!("{what}: done");
    }

    fn table(&self) {
        println!("\n{:-<124}", "");
        println!("{:<58} {:<44} {:<13} met", "figure", "measured", "goal");
        println!("{:-<124}", "");
        for f in &self.figures {
            let met = match f.met {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "",
            };
            println!("{:<58} {:<44} {:<13} {met}", f.what, f.value, f.goal);
        }
        println!("{:-<124}", "");
        println!(
            "* equal or better, up to the round-off floor (1e-12 of the peak x, 1e-9 deg): at h = 20 ns \
             both integrators are exact to working precision"
        );
    }
}

/// Least-squares line through `points`: (slope, intercept, largest relative deviation).
fn linear_fit(points: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let worst = points
        .iter()
        .map(|(x, y)| ((intercept + slope * x) - y).abs() / y)
        .fold(0.0, f64::max);
    (slope, intercept, worst)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

fn main() {
    let mut quick = false;
    let mut only = None;
    let root = cosim_native::workspace_root();
    let mut out = root.join("results").join("bench");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--only" => {
                only = args
                    .next()
                    .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
            }
            "--out" => out = args.next().map(PathBuf::from).unwrap_or(out),
            "--bench" => {} // cargo bench passes it
            other => {
                eprintln!("unknown argument {other}");
                std::process::exit(2);
            }
        }
    }
    std::fs::create_dir_all(&out).expect("output directory");
    cosim_native::logging::install(false);
    let load = |p: &Path| Fmu::load(p).unwrap_or_else(|e| panic!("{e} (run ./build_fmu.sh)"));
    let case2 = Case::load(&root.join("cases/case2.json")).expect("cases/case2.json");
    let mut b = Bench {
        plant: load(&cosim_native::default_plant_fmu()),
        controller: load(&cosim_native::default_controller_fmu()),
        root,
        out,
        quick,
        only,
        figures: Vec::new(),
        case2,
        native_loop: None,
        native_wall: None,
    };
    println!(
        "cosim-native benchmarks; load average before: {} (2 shared cores)",
        load_average()
    );
    let started = Instant::now();
    for p in [
        "profile-dostep",
        "profile-direct",
        "profile-floor",
        "profile-loop",
    ] {
        if b.only.as_ref().is_some_and(|l| l.iter().any(|s| s == p)) {
            b.profile(p);
            return;
        }
    }
    if b.wants("init") {
        b.init();
    }
    if b.wants("dostep") {
        b.dostep();
    }
    if b.wants("loop") {
        b.closed_loop();
    }
    if b.wants("scipy") {
        b.scipy();
    }
    if b.wants("fmpy") {
        b.fmpy();
    }
    if b.wants("walltime") {
        b.walltime();
    }
    b.table();
    println!(
        "took {:.1} s; load average after: {}",
        started.elapsed().as_secs_f64(),
        load_average()
    );
}
