//! Regression cases as scripted call sequences: each test replays, on one instance, the
//! calls that broke a property in a random run (its seed and call number are in the test's
//! comment), or bounds what such a call may cost.

use crate::common::load;
use crate::rules::{DISCARD, OK};
use compliant_mechanism::Plant;
use feedback_linearizing_controller::Controller;
use fmi2_slave::Model;
use fmi2_slave::fmi::fmi2::binding::{
    self as fmi2, Fmi2Binding, fmi2Component, fmi2FMUstate, fmi2Status,
};
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::time::{Duration, Instant};

/// One instance, driven call by call (NULL logger).
struct Script<'a> {
    lib: &'a Fmi2Binding,
    c: fmi2Component,
}

impl<'a> Script<'a> {
    fn new<M: Model>(lib: &'a Fmi2Binding) -> Script<'a> {
        let guid = CString::new(M::GUID).expect("GUID");
        // SAFETY: valid strings; NULL callbacks are allowed.
        let c = unsafe {
            lib.fmi2Instantiate(
                c"script".as_ptr(),
                fmi2::fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                null(),
                null(),
                0,
                0,
            )
        };
        assert!(!c.is_null(), "fmi2Instantiate failed");
        Script { lib, c }
    }
    fn set_real(&self, vr: u32, x: f64) -> fmi2Status {
        // SAFETY: one value reference and one value.
        unsafe { self.lib.fmi2SetReal(self.c, &vr, 1, &x) }
    }
    fn get_real(&self, vr: u32) -> (fmi2Status, f64) {
        let mut x = f64::NAN;
        // SAFETY: one value reference and one writable value.
        let s = unsafe { self.lib.fmi2GetReal(self.c, &vr, 1, &mut x) };
        (s, x)
    }
    fn set_string(&self, vr: u32, text: &CStr) -> fmi2Status {
        let p = text.as_ptr();
        // SAFETY: one value reference and one string.
        unsafe { self.lib.fmi2SetString(self.c, &vr, 1, &p) }
    }
    fn enter(&self) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { self.lib.fmi2EnterInitializationMode(self.c) }
    }
    fn exit(&self) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { self.lib.fmi2ExitInitializationMode(self.c) }
    }
    fn get_state(&self) -> fmi2FMUstate {
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: a writable slot holding NULL.
        assert_eq!(unsafe { self.lib.fmi2GetFMUstate(self.c, &mut s) }, OK);
        s
    }
    fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        // SAFETY: a live state of this FMU.
        unsafe { self.lib.fmi2SetFMUstate(self.c, s) }
    }
    fn free_state(&self, mut s: fmi2FMUstate) {
        // SAFETY: a live state of this FMU.
        assert_eq!(unsafe { self.lib.fmi2FreeFMUstate(self.c, &mut s) }, OK);
    }
}

impl Drop for Script<'_> {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once.
        unsafe { self.lib.fmi2FreeInstance(self.c) }
    }
}

const CONTROLLER_THETA0: u32 = 21;
const CONTROLLER_PROFILE: u32 = 46;

/// Seed 6840387348208818468, call #38893: the controller accepted theta0 = -0 (the check is
/// [0, π]), and an FMU state it saved then could not be restored ("profile: unexpected token
/// 'theta0 = -0 rad' ...": loading re-parses the profile with θ0, which must lie in (0, π)).
#[test]
fn fuzz_found_a_controller_state_saved_with_theta0_zero_restores() {
    let lib = load("feedback_linearizing_controller");
    for theta0 in [0.0, -0.0, std::f64::consts::PI] {
        let fmu = Script::new::<Controller>(&lib);
        if fmu.set_real(CONTROLLER_THETA0, theta0) != OK {
            continue; // refused when set: fine
        }
        let s = fmu.get_state();
        let status = fmu.set_state(s);
        fmu.free_state(s);
        assert_eq!(
            status, OK,
            "theta0 = {theta0:?} was accepted, but the FMU state saved with it does not restore"
        );
    }
}

/// The same defect reached from the other side: the profile is checked against θ0 when it is
/// set, θ0 may change afterwards, and the saved state no longer restores.
#[test]
fn fuzz_found_a_controller_state_saved_after_theta0_changed_restores() {
    let lib = load("feedback_linearizing_controller");
    let fmu = Script::new::<Controller>(&lib);
    // From θ0 = 30° a rise by 100° ends at 130°: accepted.
    assert_eq!(
        fmu.set_string(CONTROLLER_PROFILE, c"rise 10us by 100deg; dwell 5us"),
        OK
    );
    // From θ0 = 1.4 rad (80°) the same rise would end at 180°.
    assert_eq!(fmu.set_real(CONTROLLER_THETA0, 1.4), OK);
    let s = fmu.get_state();
    let status = fmu.set_state(s);
    fmu.free_state(s);
    assert_eq!(
        status, OK,
        "an FMU state saved in instantiated does not restore"
    );
}

const PLANT_E: u32 = 12;
const PLANT_H: u32 = 15;
const PLANT_X0: u32 = 22;

/// Seed 6840387348208818468, calls #115415 and #122446: after parameters that are each accepted
/// (E and h positive and finite), the plant's `sigma` reads as inf or NaN with fmi2OK,
/// in initialization mode and after initialization (sigma = E h p (1 − w) / (2 L) overflows).
#[test]
fn fuzz_found_plant_outputs_read_with_ok_are_finite() {
    let lib = load("compliant_mechanism");
    let outputs = [2u32, 3, 4, 5, 6, 7];
    for (e, h, x0) in [
        (1e308, 1.0, 2e-5),
        (1e308, 10.0, 0.0),
        (f64::MAX, 3e-6, 0.0),
    ] {
        let fmu = Script::new::<Plant>(&lib);
        let accepted = [
            fmu.set_real(PLANT_E, e),
            fmu.set_real(PLANT_H, h),
            fmu.set_real(PLANT_X0, x0),
        ];
        if accepted.iter().any(|s| *s != OK) {
            continue;
        }
        assert_eq!(fmu.enter(), OK);
        let mut phases = vec!["initialization mode"];
        let read = |phase: &str| {
            for vr in outputs {
                let (status, x) = fmu.get_real(vr);
                assert!(
                    status != OK || x.is_finite(),
                    "E = {e:e}, h = {h:e}, x0 = {x0:e} (each accepted): output {vr} reads {x} with fmi2OK in {phase}"
                );
            }
        };
        read(phases[0]);
        if fmu.exit() == OK {
            phases.push("stepComplete");
            read(phases[1]);
        }
    }
}

const PLANT_C: u32 = 11;

/// A step that may exhaust the integrator's step budget (a 1 s step; 1 ms at the stiffest
/// damping the plant takes, a damping ratio of 1e4) ends in fmi2OK or fmi2Discard with finite
/// outputs, in bounded time. The time is printed: the budget is a count of steps, so this is
/// what a master waits for one such call.
#[test]
fn a_step_that_may_exhaust_the_integrator_budget_ends_in_bounded_time() {
    let lib = load("compliant_mechanism");
    for (what, damping, h) in [
        ("a 1 s step", None, 1.0),
        ("1 ms at c = 0.07 N s/m", Some(0.07), 1e-3),
    ] {
        let fmu = Script::new::<Plant>(&lib);
        if let Some(c) = damping {
            assert_eq!(fmu.set_real(PLANT_C, c), OK);
        }
        assert_eq!(fmu.set_real(1, 50e-6), OK);
        assert_eq!(fmu.enter(), OK);
        assert_eq!(fmu.exit(), OK);
        let t0 = Instant::now();
        // SAFETY: a live instance.
        let status = unsafe { lib.fmi2DoStep(fmu.c, 0.0, h, 1) };
        let elapsed = t0.elapsed();
        println!(
            "{what}: status {status} after {:.3} s",
            elapsed.as_secs_f64()
        );
        assert!(status == OK || status == DISCARD, "{what}: status {status}");
        assert!(elapsed < Duration::from_secs(5), "{what}: {elapsed:?}");
        for vr in [2, 3, 4, 5, 6, 7] {
            let (s, x) = fmu.get_real(vr);
            assert!(s == OK && x.is_finite(), "{what}: output {vr} = {x} ({s})");
        }
    }
}
