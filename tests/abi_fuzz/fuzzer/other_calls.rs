//! The other calls: the derivative functions these FMUs do not offer (always fmi2Error),
//! fmi2GetXxxStatus, and every function with a NULL instance.

use super::Fuzzer;
use crate::rules::{ERROR, FUNCS, Func, Func as F, OK, STATUS_NAMES, exact};
use fmi2_slave::fmi::fmi2::binding::{
    self as fmi2, fmi2Boolean, fmi2Byte, fmi2Component, fmi2FMUstate, fmi2Integer, fmi2Real,
    fmi2Status, fmi2String,
};
use std::ffi::c_char;
use std::ptr::{null, null_mut};
use std::time::Instant;

impl Fuzzer {
    pub(super) fn derivatives(&mut self, k: usize, i: usize, f: Func) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let vrs = [1u32, 2];
        let orders = [1 as fmi2Integer, 1];
        let mut values = [0.0 as fmi2Real; 2];
        let known = [0.5 as fmi2Real; 2];
        let n = self.rng.below(3);
        self.before(k, f, "");
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: arrays of 2 elements, n <= 2.
        let status = unsafe {
            match f {
                F::GetDirectionalDerivative => lib.fmi2GetDirectionalDerivative(
                    c,
                    vrs.as_ptr(),
                    n,
                    vrs.as_ptr(),
                    n,
                    known.as_ptr(),
                    values.as_mut_ptr(),
                ),
                F::SetRealInputDerivatives => lib.fmi2SetRealInputDerivatives(
                    c,
                    vrs.as_ptr(),
                    n,
                    orders.as_ptr(),
                    known.as_ptr(),
                ),
                _ => lib.fmi2GetRealOutputDerivatives(
                    c,
                    vrs.as_ptr(),
                    n,
                    orders.as_ptr(),
                    values.as_mut_ptr(),
                ),
            }
        };
        self.after(k, f, status, t0.elapsed(), String::new());
        // Not offered (providesDirectionalDerivative = false, maxOutputDerivativeOrder = 0,
        // canInterpolateInputs = false): always fmi2Error.
        self.expect(f, status, states, true, false);
    }

    pub(super) fn status(&mut self, k: usize, i: usize, f: Func) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let kind = if self.rng.chance(0.8) {
            self.rng.below(4) as u32
        } else {
            *self.rng.pick(&[4, 5, 100, u32::MAX])
        };
        let null_value = self.rng.chance(0.05);
        let mut status_out: fmi2Status = 99;
        let mut real = f64::NAN;
        let mut int: fmi2Integer = 0;
        let mut boolean: fmi2Boolean = 7;
        let mut text: fmi2String = null();
        let what = format!("kind {kind}{}", if null_value { ", NULL" } else { "" });
        self.before(k, f, &what);
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: every out pointer is NULL or writable.
        let status = unsafe {
            match f {
                F::GetStatus => lib.fmi2GetStatus(
                    c,
                    kind,
                    if null_value {
                        null_mut()
                    } else {
                        &mut status_out
                    },
                ),
                F::GetRealStatus => {
                    lib.fmi2GetRealStatus(c, kind, if null_value { null_mut() } else { &mut real })
                }
                F::GetIntegerStatus => lib.fmi2GetIntegerStatus(
                    c,
                    kind,
                    if null_value { null_mut() } else { &mut int },
                ),
                F::GetBooleanStatus => lib.fmi2GetBooleanStatus(
                    c,
                    kind,
                    if null_value { null_mut() } else { &mut boolean },
                ),
                _ => lib.fmi2GetStringStatus(
                    c,
                    kind,
                    if null_value { null_mut() } else { &mut text },
                ),
            }
        };
        self.after(k, f, status, t0.elapsed(), what);
        let answerable = match f {
            F::GetRealStatus => kind == fmi2::fmi2StatusKind_fmi2LastSuccessfulTime,
            F::GetBooleanStatus => kind == fmi2::fmi2StatusKind_fmi2Terminated,
            _ => false,
        };
        self.expect(f, status, states, !answerable || null_value, true);
        if status != OK {
            return;
        }
        match f {
            F::GetRealStatus => {
                let known = self.sides[k].insts[i].time;
                if !real.is_finite() || known.is_some_and(|t| t.to_bits() != real.to_bits()) {
                    self.violation(format!(
                        "fmi2LastSuccessfulTime is {real:e}; the master drove it to {known:?}"
                    ));
                }
                if exact(states).is_some() {
                    self.sides[k].insts[i].time = Some(real);
                }
            }
            F::GetBooleanStatus if boolean != 0 => {
                self.violation(format!("fmi2Terminated reads {boolean}"));
            }
            _ => {}
        }
    }

    /// Every function with a NULL instance: fmi2Error (or nothing for fmi2FreeInstance).
    pub(super) fn null_instance(&mut self, k: usize) {
        let f = *self.rng.pick(&FUNCS);
        if f.call().is_none() {
            return;
        }
        let c: fmi2Component = null_mut();
        let mut real = 0.0;
        let mut size = 0usize;
        let mut slot: fmi2FMUstate = null_mut();
        let vr = [1u32];
        let mut int = [0 as fmi2Integer];
        let mut strs = [null::<c_char>()];
        let text = [c"case1".as_ptr()];
        let bytes = [0 as fmi2Byte; 16];
        let mut buffer = [0 as fmi2Byte; 16];
        self.before(k, f, "instance NULL");
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: every pointer argument is valid; the instance is NULL, which the FMU must refuse.
        let status = unsafe {
            match f {
                F::FreeInstance => {
                    lib.fmi2FreeInstance(c);
                    OK // returns nothing: that it returns is the test
                }
                F::SetDebugLogging => lib.fmi2SetDebugLogging(c, 1, 0, null()),
                F::SetupExperiment => lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
                F::EnterInitializationMode => lib.fmi2EnterInitializationMode(c),
                F::ExitInitializationMode => lib.fmi2ExitInitializationMode(c),
                F::Terminate => lib.fmi2Terminate(c),
                F::Reset => lib.fmi2Reset(c),
                F::GetReal => lib.fmi2GetReal(c, vr.as_ptr(), 1, &mut real),
                F::SetReal => lib.fmi2SetReal(c, vr.as_ptr(), 1, &real),
                F::GetInteger => lib.fmi2GetInteger(c, vr.as_ptr(), 1, int.as_mut_ptr()),
                F::SetInteger => lib.fmi2SetInteger(c, vr.as_ptr(), 1, int.as_ptr()),
                F::GetBoolean => lib.fmi2GetBoolean(c, vr.as_ptr(), 1, int.as_mut_ptr()),
                F::SetBoolean => lib.fmi2SetBoolean(c, vr.as_ptr(), 1, int.as_ptr()),
                F::GetString => lib.fmi2GetString(c, vr.as_ptr(), 1, strs.as_mut_ptr()),
                F::SetString => lib.fmi2SetString(c, vr.as_ptr(), 1, text.as_ptr()),
                F::GetFmuState => lib.fmi2GetFMUstate(c, &mut slot),
                F::SetFmuState => lib.fmi2SetFMUstate(c, null_mut()),
                F::FreeFmuState => lib.fmi2FreeFMUstate(c, &mut slot),
                F::SerializedFmuStateSize => {
                    lib.fmi2SerializedFMUstateSize(c, null_mut(), &mut size)
                }
                F::SerializeFmuState => {
                    lib.fmi2SerializeFMUstate(c, null_mut(), buffer.as_mut_ptr(), 16)
                }
                F::DeSerializeFmuState => {
                    lib.fmi2DeSerializeFMUstate(c, bytes.as_ptr(), 16, &mut slot)
                }
                F::GetDirectionalDerivative => lib.fmi2GetDirectionalDerivative(
                    c,
                    vr.as_ptr(),
                    1,
                    vr.as_ptr(),
                    1,
                    &real,
                    &mut real,
                ),
                F::SetRealInputDerivatives => {
                    lib.fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, int.as_ptr(), &real)
                }
                F::GetRealOutputDerivatives => {
                    lib.fmi2GetRealOutputDerivatives(c, vr.as_ptr(), 1, int.as_ptr(), &mut real)
                }
                F::DoStep => lib.fmi2DoStep(c, 0.0, 1e-8, 1),
                F::CancelStep => lib.fmi2CancelStep(c),
                F::GetStatus => {
                    let mut s: fmi2Status = 0;
                    lib.fmi2GetStatus(c, 0, &mut s)
                }
                F::GetRealStatus => lib.fmi2GetRealStatus(c, 2, &mut real),
                F::GetIntegerStatus => lib.fmi2GetIntegerStatus(c, 0, int.as_mut_ptr()),
                F::GetBooleanStatus => lib.fmi2GetBooleanStatus(c, 3, int.as_mut_ptr()),
                _ => lib.fmi2GetStringStatus(c, 0, strs.as_mut_ptr()),
            }
        };
        self.after(k, f, status, t0.elapsed(), "instance NULL".into());
        if status != ERROR && f != F::FreeInstance {
            self.violation(format!(
                "{} with a NULL instance returned {}",
                f.name(),
                STATUS_NAMES[(status as usize).min(6)]
            ));
        }
        if !slot.is_null() {
            self.violation(format!(
                "{} with a NULL instance made an FMU state",
                f.name()
            ));
        }
    }
}
