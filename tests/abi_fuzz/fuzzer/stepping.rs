//! Stepping: fmi2DoStep with good, tiny, huge, zero, negative and non-finite step sizes at right
//! and wrong communication points, and fmi2GetRealStatus for the time an instance reached.

use super::{Fuzzer, MAX_HUGE_STEPS};
use crate::rules::{
    DISCARD, ERROR, Func as F, OK, WARNING, allowed_everywhere, allowed_somewhere, bit, exact,
};
use fmi2_slave::fmi::fmi2::binding as fmi2;
use fmi2_slave::state::State;
use fmi2_slave::{Causality, Kind};
use std::time::Instant;

impl Fuzzer {
    /// The invariant after any call that returned OK: valid inputs (zero force for the plant,
    /// the shuttle at rest at x = 0 for the controller) let every Real be read, and the state
    /// saves and restores.
    fn check_goes_on(&mut self, k: usize, i: usize, after: &str) {
        let c = self.sides[k].insts[i].c;
        let side = &self.sides[k];
        let inputs: Vec<fmi2::fmi2ValueReference> = side
            .vars
            .iter()
            .filter(|v| v.causality == Causality::Input && v.kind == Kind::Real)
            .map(|v| v.vr)
            .collect();
        let reals: Vec<fmi2::fmi2ValueReference> = side
            .vars
            .iter()
            .filter(|v| v.kind == Kind::Real)
            .map(|v| v.vr)
            .collect();
        let zeros = vec![0.0; inputs.len()];
        let mut out = vec![0.0; reals.len()];
        let mut state: fmi2::fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: a live instance, arrays of the lengths given, a NULL state slot to fill.
        let (set, get, save, restore, free) = unsafe {
            let lib = &side.lib;
            (
                lib.fmi2SetReal(c, inputs.as_ptr(), inputs.len(), zeros.as_ptr()),
                lib.fmi2GetReal(c, reals.as_ptr(), reals.len(), out.as_mut_ptr()),
                lib.fmi2GetFMUstate(c, &mut state),
                lib.fmi2SetFMUstate(c, state),
                lib.fmi2FreeFMUstate(c, &mut state),
            )
        };
        let statuses = [set, get, save, restore, free];
        if statuses.iter().any(|&s| s != OK) || out.iter().any(|x| !x.is_finite()) {
            self.violation(format!(
                "after {after} returned OK on the {}: valid inputs, reading every Real and a state round trip gave {statuses:?}",
                self.sides[k].label
            ));
        }
    }

    /// Asks the FMU for its time (a recorded call); None if it may not say.
    pub(super) fn ask_time(&mut self, k: usize, i: usize) -> Option<f64> {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let mut t = f64::NAN;
        self.before(k, F::GetRealStatus, "fmi2LastSuccessfulTime");
        let t0 = Instant::now();
        // SAFETY: a live instance and a writable Real.
        let status = unsafe {
            self.sides[k].lib.fmi2GetRealStatus(
                c,
                fmi2::fmi2StatusKind_fmi2LastSuccessfulTime,
                &mut t,
            )
        };
        self.after(
            k,
            F::GetRealStatus,
            status,
            t0.elapsed(),
            "fmi2LastSuccessfulTime".into(),
        );
        self.expect(F::GetRealStatus, status, states, false, true);
        (status == OK).then_some(t)
    }

    pub(super) fn do_step(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let mut time = self.sides[k].insts[i].time;
        if time.is_none() && allowed_somewhere(F::GetRealStatus, states) {
            time = self.ask_time(k, i);
            if let Some(t) = time
                && exact(states).is_some()
            {
                self.sides[k].insts[i].time = Some(t);
            }
        }
        let rng = &mut self.rng;
        let h = match rng.below(100) {
            0..=54 => 2e-8,
            55..=84 => rng.log_uniform(1e-12, 2e-6),
            85..=89 => rng.log_uniform(2e-6, 1e-4),
            90..=94 => *rng.pick(&[0.0, -2e-8, f64::NAN, f64::INFINITY, -f64::INFINITY]),
            95..=96 => *rng.pick(&[5e-324, 1e-300, f64::MIN_POSITIVE]),
            _ if self.sides[k].huge_steps < MAX_HUGE_STEPS => {
                self.sides[k].huge_steps += 1;
                rng.log_uniform(1e-3, 1.0)
            }
            _ => 2e-8,
        };
        let rng = &mut self.rng;
        let base = time.unwrap_or(0.0);
        let (t, point_bad) = match rng.below(20) {
            0 => (base + 1e-3 + 10.0 * h.abs().min(1.0), true),
            1 => (*rng.pick(&[f64::NAN, f64::INFINITY, -1.0, 1e300]), true),
            2 => (base * (1.0 + 1e-13), false),
            _ => (base, false),
        };
        let point_bad =
            time.is_some() && point_bad && (t - base).abs() > 1e-6 * base.abs().max(1.0)
                || !t.is_finite();
        let h_bad = !(h.is_finite() && h > 0.0);
        let no_prior = *self.rng.pick(&[0, 1, 1, 5]);
        let what = format!("t = {t:e}, h = {h:e}");
        self.before(k, F::DoStep, &what);
        let t0 = Instant::now();
        // SAFETY: a live instance; plain values.
        let status = unsafe { self.sides[k].lib.fmi2DoStep(c, t, h, no_prior) };
        let elapsed = t0.elapsed();
        self.after(k, F::DoStep, status, elapsed, what);
        let must_fail = h_bad || point_bad;
        self.expect(F::DoStep, status, states, must_fail, false);
        let legal = allowed_everywhere(F::DoStep, states) && exact(states).is_some();
        match status {
            OK | WARNING => {
                self.sides[k].steps_ok += 1;
                let inst = &mut self.sides[k].insts[i];
                inst.states = bit(State::StepComplete);
                inst.time = Some(t + h);
                if self.rng.chance(0.2) {
                    self.check_goes_on(k, i, &format!("fmi2DoStep(t = {t:e}, h = {h:e})"));
                }
            }
            DISCARD => {
                let inst = &mut self.sides[k].insts[i];
                inst.states = bit(State::StepFailed);
                inst.time = None;
                if let Some(reached) = self.ask_time(k, i) {
                    self.sides[k].insts[i].time = Some(reached);
                    if !(reached.is_finite() && reached >= t && reached <= t + h) {
                        self.violation(format!(
                            "fmi2DoStep(t = {t:e}, h = {h:e}) discarded, but the last successful time is {reached:e}"
                        ));
                    }
                }
            }
            ERROR if legal && !must_fail => {
                // Refused (the state stays) or failed (the state is error): ask.
                let inst = &mut self.sides[k].insts[i];
                inst.states = bit(State::StepComplete) | bit(State::Error);
                let answer = self.ask_time(k, i);
                let inst = &mut self.sides[k].insts[i];
                inst.states = if answer.is_some() {
                    bit(State::StepComplete)
                } else {
                    bit(State::Error)
                };
            }
            _ => {}
        }
    }
}
