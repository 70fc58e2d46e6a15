//! The other calls: the derivative functions (directional derivatives and input derivatives,
//! offered by the plant; output derivatives, offered by the controller), the Model Exchange
//! functions on these Co-Simulation instances (always fmi2Error), fmi2GetXxxStatus, and every
//! function with a NULL instance.

use super::Fuzzer;
use crate::rules::{ERROR, FUNCS, Func, Func as F, OK, STATUS_NAMES, exact};
use crate::values::weird_real;
use fmi2_slave::fmi::fmi2::binding::{
    self as fmi2, fmi2Boolean, fmi2Byte, fmi2Component, fmi2EventInfo, fmi2FMUstate, fmi2Integer,
    fmi2Real, fmi2Status, fmi2String,
};
use std::ffi::c_char;
use std::ptr::{null, null_mut};
use std::time::Instant;

impl Fuzzer {
    pub(super) fn derivatives(&mut self, k: usize, i: usize, f: Func) {
        if f == F::GetDirectionalDerivative && k == 0 && self.rng.chance(0.6) {
            return self.directional_derivative(k, i);
        }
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
        // What each FMU offers: the plant directional derivatives (they take no input, F =
        // value reference 1, as an unknown: with n = 0 there is nothing to refuse) and input
        // derivatives (canInterpolateInputs: of its input F, order 1, accepted; value
        // reference 2 is its output x, refused); the controller and the actuator output
        // derivatives (maxOutputDerivativeOrder = 2: value reference 1 is the controller's input
        // x and the actuator's input V_cmd, refused). Everything else is not offered: always
        // fmi2Error.
        let offered = match f {
            F::GetDirectionalDerivative => k == 0 && n == 0,
            F::SetRealInputDerivatives => k == 0 && n <= 1,
            _ => k != 0 && n == 0,
        };
        self.expect(f, status, states, !offered, offered);
    }

    /// The plant's directional derivatives with outputs and state derivatives as unknowns and
    /// x, v, F as knowns (sometimes an unknown or a known that is none, or a seed that is not
    /// finite): fmi2Error where not allowed or refused, and finite values when fmi2OK.
    fn directional_derivative(&mut self, k: usize, i: usize) {
        let f = F::GetDirectionalDerivative;
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        const UNKNOWNS: [u32; 8] = [2, 3, 4, 5, 6, 7, 8, 9];
        const KNOWNS: [u32; 3] = [1, 2, 3];
        let nu = 1 + self.rng.below(4);
        let nk = 1 + self.rng.below(3);
        let mut unknowns: Vec<u32> = (0..nu).map(|_| *self.rng.pick(&UNKNOWNS)).collect();
        let mut knowns: Vec<u32> = (0..nk).map(|_| *self.rng.pick(&KNOWNS)).collect();
        let mut seeds: Vec<f64> = (0..nk).map(|_| self.rng.below(5) as f64 - 2.0).collect();
        let mut bad = false;
        match self.rng.below(10) {
            0 => {
                unknowns[0] = *self.rng.pick(&[1, 10, 22, 99, u32::MAX]);
                bad = true;
            }
            1 => {
                knowns[0] = *self.rng.pick(&[4, 8, 11, 99, u32::MAX]);
                bad = true;
            }
            2 => {
                seeds[0] = weird_real(&mut self.rng);
                bad = !seeds[0].is_finite();
            }
            _ => {}
        }
        let mut out = vec![f64::NAN; nu];
        let what = format!("unknowns {unknowns:?} knowns {knowns:?} seeds {seeds:?}");
        self.before(k, f, &what);
        let t0 = Instant::now();
        // SAFETY: each array has the length passed with it.
        let status = unsafe {
            self.sides[k].lib.fmi2GetDirectionalDerivative(
                c,
                unknowns.as_ptr(),
                nu,
                knowns.as_ptr(),
                nk,
                seeds.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        self.after(k, f, status, t0.elapsed(), what);
        self.expect(f, status, states, bad, false);
        if status == OK && out.iter().any(|v| !v.is_finite()) {
            self.violation(format!(
                "fmi2GetDirectionalDerivative returned fmi2OK with {out:?}"
            ));
        }
    }

    /// A Model Exchange function on a Co-Simulation instance: fmi2Error in every state (the
    /// controller: not supported at all), with arguments that would be valid for Model
    /// Exchange, or NULL arrays.
    pub(super) fn model_exchange(&mut self, k: usize, i: usize, f: Func) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let n = if self.rng.chance(0.8) {
            2
        } else {
            self.rng.below(4)
        };
        let null = self.rng.chance(0.1);
        let mut x = [1e-6 as fmi2Real, 0.1, 0.0, 0.0];
        let x_ptr = if null { null_mut() } else { x.as_mut_ptr() };
        let mut info = fmi2EventInfo {
            newDiscreteStatesNeeded: 0,
            terminateSimulation: 0,
            nominalsOfContinuousStatesChanged: 0,
            valuesOfContinuousStatesChanged: 0,
            nextEventTimeDefined: 0,
            nextEventTime: 0.0,
        };
        let (mut event, mut terminate) = (0 as fmi2Boolean, 0 as fmi2Boolean);
        let time = weird_real(&mut self.rng);
        let what = format!("n {n}{}", if null { ", NULL" } else { "" });
        self.before(k, f, &what);
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: arrays of 4 elements (n <= 3) or NULL; the other pointers are valid.
        let status = unsafe {
            match f {
                F::EnterEventMode => lib.fmi2EnterEventMode(c),
                F::NewDiscreteStates => lib.fmi2NewDiscreteStates(c, &mut info),
                F::EnterContinuousTimeMode => lib.fmi2EnterContinuousTimeMode(c),
                F::CompletedIntegratorStep => {
                    lib.fmi2CompletedIntegratorStep(c, 1, &mut event, &mut terminate)
                }
                F::SetTime => lib.fmi2SetTime(c, time),
                F::SetContinuousStates => lib.fmi2SetContinuousStates(c, x_ptr, n),
                F::GetDerivatives => lib.fmi2GetDerivatives(c, x_ptr, n),
                F::GetEventIndicators => lib.fmi2GetEventIndicators(c, x_ptr, n),
                F::GetContinuousStates => lib.fmi2GetContinuousStates(c, x_ptr, n),
                _ => lib.fmi2GetNominalsOfContinuousStates(c, x_ptr, n),
            }
        };
        self.after(k, f, status, t0.elapsed(), what);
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
        // A Co-Simulation-only FMU (the controller) does not export the Model Exchange
        // functions.
        if f.call().is_none() || (!self.sides[k].model_exchange && f.model_exchange()) {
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
                F::GetStringStatus => lib.fmi2GetStringStatus(c, 0, strs.as_mut_ptr()),
                F::EnterEventMode => lib.fmi2EnterEventMode(c),
                F::NewDiscreteStates => {
                    let mut info = std::mem::zeroed::<fmi2EventInfo>();
                    lib.fmi2NewDiscreteStates(c, &mut info)
                }
                F::EnterContinuousTimeMode => lib.fmi2EnterContinuousTimeMode(c),
                F::CompletedIntegratorStep => {
                    let (mut e, mut t) = (0, 0);
                    lib.fmi2CompletedIntegratorStep(c, 1, &mut e, &mut t)
                }
                F::SetTime => lib.fmi2SetTime(c, 0.0),
                F::SetContinuousStates => lib.fmi2SetContinuousStates(c, &real, 1),
                F::GetDerivatives => lib.fmi2GetDerivatives(c, &mut real, 1),
                F::GetEventIndicators => lib.fmi2GetEventIndicators(c, &mut real, 1),
                F::GetContinuousStates => lib.fmi2GetContinuousStates(c, &mut real, 1),
                _ => lib.fmi2GetNominalsOfContinuousStates(c, &mut real, 1),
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
