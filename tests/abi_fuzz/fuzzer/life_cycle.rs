//! The life-cycle calls: fmi2Instantiate (valid, and with every argument wrong in turn),
//! fmi2FreeInstance, the platform and version strings, fmi2SetDebugLogging, fmi2SetupExperiment,
//! and the calls without arguments (enter and exit initialization mode, terminate, reset, cancel
//! step), each checked against the state and updating the shadow.

use super::Fuzzer;
use crate::rules::{ERROR, Func, Func as F, OK, bit};
use crate::shadow::Inst;
use crate::values::c_bytes;
use fmi2_slave::fmi::fmi2::binding::{self as fmi2, fmi2CallbackFunctions, fmi2String};
use fmi2_slave::instance::MIN_TOLERANCE;
use fmi2_slave::state::State;
use std::ffi::{CStr, CString};
use std::ptr::null;
use std::time::Instant;

impl Fuzzer {
    pub(super) fn instantiate(&mut self, k: usize, valid: bool) {
        let rng = &mut self.rng;
        let id = self.sides[k].next_id;
        let name = CString::new(format!("{}{id}", self.sides[k].label)).expect("name");
        let bad_name = c_bytes(b"inst\xff\xfe");
        let other = &self.sides[Self::other(k)].guid;
        let wrong_guid = c"{00000000-0000-0000-0000-000000000000}";
        let resources = [
            c"file:///tmp/resources/".as_ptr(),
            c"".as_ptr(),
            c"not a URI %zz".as_ptr(),
            null(),
        ];
        let (mut name_p, mut kind, mut guid_p) = (
            name.as_ptr(),
            fmi2::fmi2Type_fmi2CoSimulation,
            self.sides[k].guid.as_ptr(),
        );
        let mut how = "valid".to_string();
        if !valid {
            match rng.below(6) {
                0 => (name_p, how) = (null(), "instanceName NULL".into()),
                1 => (name_p, how) = (bad_name.as_ptr(), "instanceName not UTF-8".into()),
                2 => {
                    kind = *rng.pick(&[fmi2::fmi2Type_fmi2ModelExchange, 2, 77, u32::MAX]);
                    how = format!("fmuType {kind}");
                }
                3 => (guid_p, how) = (null(), "GUID NULL".into()),
                4 => (guid_p, how) = (wrong_guid.as_ptr(), "wrong GUID".into()),
                _ => (guid_p, how) = (other.as_ptr(), "the other FMU's GUID".into()),
            }
        }
        let resource = *rng.pick(&resources);
        let functions: *const fmi2CallbackFunctions = if rng.chance(0.35) {
            &*self.functions
        } else {
            null()
        };
        let visible = *rng.pick(&[0, 1, 7]);
        let logging = *rng.pick(&[0, 1, 0]);
        let what = format!("{how}, logger {}", !functions.is_null());
        self.before(k, F::Instantiate, &what);
        let t0 = Instant::now();
        // SAFETY: every pointer is NULL or a NUL-terminated string / callback table alive for the
        // whole run.
        let c = unsafe {
            self.sides[k]
                .lib
                .fmi2Instantiate(name_p, kind, guid_p, resource, functions, visible, logging)
        };
        let elapsed = t0.elapsed();
        let status = if c.is_null() { ERROR } else { OK };
        self.after(k, F::Instantiate, status, elapsed, what);
        // The plant and the actuator offer Model Exchange too: an instance of that type is
        // valid, but the fuzzer drives Co-Simulation instances (the Model Exchange life cycle is
        // tests/test_model_exchange.py's and model_exchange.rs's), so it is freed at once.
        let model_exchange = kind == fmi2::fmi2Type_fmi2ModelExchange;
        let offers = self.sides[k].model_exchange;
        if model_exchange && offers && !c.is_null() {
            let plausible = name_p == name.as_ptr() && guid_p == self.sides[k].guid.as_ptr();
            if !plausible {
                self.violation(format!("fmi2Instantiate accepted an instance with {how}"));
            }
            // SAFETY: an instance this library just handed out.
            unsafe { self.sides[k].lib.fmi2FreeInstance(c) };
            return;
        }
        if model_exchange && offers {
            let label = self.sides[k].label;
            self.violation(format!(
                "fmi2Instantiate refused fmi2ModelExchange for the {label}"
            ));
        }
        if valid && c.is_null() {
            self.violation("fmi2Instantiate returned NULL for valid arguments".into());
        }
        if !valid && !c.is_null() {
            self.violation(format!("fmi2Instantiate accepted an instance with {how}"));
        }
        if !c.is_null() {
            let side = &mut self.sides[k];
            side.next_id += 1;
            side.insts.push(Inst {
                c,
                id,
                states: bit(State::Instantiated),
                time: Some(0.0),
                profile: Some(b"case1".to_vec()),
                expensive: false,
            });
        }
    }

    pub(super) fn free_instance(&mut self, k: usize, i: usize) {
        let inst = self.sides[k].insts.swap_remove(i);
        self.current = Some(inst.id);
        let what = format!("instance {}", inst.id);
        self.before(k, F::FreeInstance, &what);
        let t0 = Instant::now();
        // SAFETY: a live instance of this library, freed once and forgotten.
        unsafe { self.sides[k].lib.fmi2FreeInstance(inst.c) };
        self.after(k, F::FreeInstance, OK, t0.elapsed(), what);
    }

    pub(super) fn platform(&mut self, k: usize, f: Func) {
        self.before(k, f, "");
        let t0 = Instant::now();
        // SAFETY: no arguments; the result is a static string.
        let p = unsafe {
            if f == F::GetTypesPlatform {
                self.sides[k].lib.fmi2GetTypesPlatform()
            } else {
                self.sides[k].lib.fmi2GetVersion()
            }
        };
        let elapsed = t0.elapsed();
        // SAFETY: checked for NULL; the FMU returns a static NUL-terminated string.
        let text = (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_owned());
        self.after(k, f, OK, elapsed, String::new());
        let due: &CStr = if f == F::GetTypesPlatform {
            c"default"
        } else {
            c"2.0"
        };
        if text.as_deref() != Some(due) {
            self.violation(format!("{} returned {text:?}", f.name()));
        }
    }

    pub(super) fn set_debug_logging(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let categories = self.sides[k].categories;
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).expect("category"))
            .collect();
        let unknown = c"logEverything";
        let bad = c_bytes(b"log\xffCalls");
        let n = self.rng.below(4);
        let mut ptrs: Vec<fmi2String> = Vec::new();
        let mut bad_arg = false;
        for _ in 0..n {
            match self.rng.below(10) {
                0 => {
                    ptrs.push(unknown.as_ptr());
                    bad_arg = true;
                }
                1 => {
                    ptrs.push(bad.as_ptr());
                    bad_arg = true;
                }
                2 => {
                    ptrs.push(null());
                    bad_arg = true;
                }
                _ => ptrs.push(self.rng.pick(&owned).as_ptr()),
            }
        }
        let array = if n > 0 && self.rng.chance(0.05) {
            bad_arg = true;
            null()
        } else if n == 0 && self.rng.chance(0.5) {
            null()
        } else {
            ptrs.as_ptr()
        };
        let on = *self.rng.pick(&[0, 1, 1, -3]);
        let what = format!(
            "on {on}, {n} categories{}",
            if bad_arg { " (bad)" } else { "" }
        );
        self.before(k, F::SetDebugLogging, &what);
        let t0 = Instant::now();
        // SAFETY: `array` is NULL or points to `n` pointers, each NULL or a live C string.
        let status = unsafe { self.sides[k].lib.fmi2SetDebugLogging(c, on, n, array) };
        self.after(k, F::SetDebugLogging, status, t0.elapsed(), what);
        self.expect(F::SetDebugLogging, status, states, bad_arg, true);
    }

    pub(super) fn setup_experiment(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let rng = &mut self.rng;
        let tol_defined = *rng.pick(&[0, 1, 1, 2]);
        let tolerance = if rng.chance(0.7) {
            *rng.pick(&[1e-9, 1e-6, 1e-10, 1e-4])
        } else {
            *rng.pick(&[
                0.0,
                -1e-6,
                f64::NAN,
                f64::INFINITY,
                1.0,
                0.5,
                1e-14,
                1e-15,
                1e-300,
            ])
        };
        let start = if rng.chance(0.8) {
            0.0
        } else {
            *rng.pick(&[
                1e-6,
                -1.0,
                1e4,
                1.7e9,
                1e10,
                1e300,
                f64::NAN,
                f64::NEG_INFINITY,
                5e-324,
            ])
        };
        let stop_defined = *rng.pick(&[0, 0, 1]);
        let stop = if rng.chance(0.7) {
            start + rng.pick(&[1e-4, 1e-3, 1.0])
        } else {
            *rng.pick(&[start, start - 1.0, f64::NAN, f64::INFINITY, 1e300])
        };
        let tol_bad = tol_defined != 0
            && !(tolerance.is_finite() && (MIN_TOLERANCE..1.0).contains(&tolerance));
        let stop_bad = stop_defined != 0 && !(stop.is_finite() && stop >= start);
        let bad = tol_bad || !start.is_finite() || stop_bad;
        let what = format!(
            "tolerance {tolerance:e} ({tol_defined}), start {start:e}, stop {stop:e} ({stop_defined})"
        );
        self.before(k, F::SetupExperiment, &what);
        let t0 = Instant::now();
        // SAFETY: a live instance; the other arguments are plain values.
        let status = unsafe {
            self.sides[k].lib.fmi2SetupExperiment(
                c,
                tol_defined,
                tolerance,
                start,
                stop_defined,
                stop,
            )
        };
        self.after(k, F::SetupExperiment, status, t0.elapsed(), what);
        self.expect(F::SetupExperiment, status, states, bad, true);
        if status == OK {
            let inst = &mut self.sides[k].insts[i];
            inst.time = Some(start);
            inst.expensive |= tol_defined != 0 && tolerance < 1e-12;
        }
    }

    pub(super) fn simple(&mut self, k: usize, i: usize, f: Func) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        self.before(k, f, "");
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: a live instance.
        let status = unsafe {
            match f {
                F::EnterInitializationMode => lib.fmi2EnterInitializationMode(c),
                F::ExitInitializationMode => lib.fmi2ExitInitializationMode(c),
                F::Terminate => lib.fmi2Terminate(c),
                F::Reset => lib.fmi2Reset(c),
                _ => lib.fmi2CancelStep(c),
            }
        };
        self.after(k, f, status, t0.elapsed(), String::new());
        let must_pass = f != F::ExitInitializationMode && f != F::CancelStep;
        self.expect(f, status, states, f == F::CancelStep, must_pass);
        if status != OK {
            return;
        }
        let inst = &mut self.sides[k].insts[i];
        match f {
            F::EnterInitializationMode => inst.states = bit(State::InitializationMode),
            F::ExitInitializationMode => inst.states = bit(State::StepComplete),
            F::Terminate => inst.states = bit(State::Terminated),
            F::Reset => {
                inst.states = bit(State::Instantiated);
                inst.time = Some(0.0);
                inst.profile = Some(b"case1".to_vec());
                inst.expensive = false;
            }
            _ => {}
        }
    }
}
