//! Random call sequences through the C ABI on Model Exchange instances of the plant (the main
//! fuzzer drives Co-Simulation instances). The fuzzer keeps an exact shadow of the instance's
//! life-cycle state and continuous states, and checks every call against it and the layer's
//! table (`fmi2_slave::state::Call` with `Interface::ModelExchange`, as `rules.rs` does for
//! Co-Simulation): a call the state does not allow returns fmi2Error and changes nothing; a legal
//! one gives the status its arguments imply (fmi2Discard only from fmi2GetDerivatives, beyond
//! the stiffness range or where the acceleration overflows); states read back bit for bit as
//! set; every Real, derivative, nominal and directional derivative read with fmi2OK is finite; an
//! FMU state restores the life-cycle state and the continuous states it was taken with.
//!
//! `ABI_FUZZ_ME_SEED=<u64> ABI_FUZZ_ME_CALLS=<n> cargo test --release --test abi_fuzz model_exchange`

use crate::common::load;
use crate::rng::Rng;
use crate::values::weird_real;
use compliant_mechanism::Plant;
use fmi2_slave::Model;
use fmi2_slave::fmi::fmi2::binding::{
    self as fmi2, Fmi2Binding, fmi2Boolean, fmi2Component, fmi2EventInfo, fmi2FMUstate, fmi2Status,
    fmi2ValueReference,
};
use fmi2_slave::state::{Call, Interface, State};
use std::ffi::CString;
use std::ptr::{null, null_mut};

const OK: fmi2Status = fmi2::fmi2Status_fmi2OK;
const WARNING: fmi2Status = fmi2::fmi2Status_fmi2Warning;
const DISCARD: fmi2Status = fmi2::fmi2Status_fmi2Discard;
const ERROR: fmi2Status = fmi2::fmi2Status_fmi2Error;

/// |x| [m] of the plant's default suspension beyond which the exact elastica refuses
/// (u = 0.95 of 4 cantilevers of 125 µm).
const X_LIMIT: f64 = 0.95 * 4.0 * 125e-6;

/// The ME functions and the common ones that matter here.
#[derive(Debug, Clone, Copy, PartialEq)]
enum F {
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetNominals,
    GetReal,
    SetForce,
    DirectionalDerivative,
    GetFmuState,
    SetFmuState,
    Terminate,
    Reset,
    DoStep,
}

impl F {
    fn call(self) -> Call {
        match self {
            F::SetupExperiment => Call::SetupExperiment,
            F::EnterInitializationMode => Call::EnterInitializationMode,
            F::ExitInitializationMode => Call::ExitInitializationMode,
            F::EnterEventMode => Call::EnterEventMode,
            F::NewDiscreteStates => Call::NewDiscreteStates,
            F::EnterContinuousTimeMode => Call::EnterContinuousTimeMode,
            F::CompletedIntegratorStep => Call::CompletedIntegratorStep,
            F::SetTime => Call::SetTime,
            F::SetContinuousStates => Call::SetContinuousStates,
            F::GetContinuousStates | F::GetEventIndicators => Call::GetEventIndicators,
            F::GetDerivatives => Call::GetDerivatives,
            F::GetNominals => Call::GetNominalsOfContinuousStates,
            F::GetReal => Call::Get,
            F::SetForce => Call::SetReal,
            F::DirectionalDerivative => Call::GetDirectionalDerivative,
            F::GetFmuState | F::SetFmuState => Call::FmuState,
            F::Terminate => Call::Terminate,
            F::Reset => Call::Reset,
            F::DoStep => Call::DoStep,
        }
    }
}

const ALL: [F; 21] = [
    F::SetupExperiment,
    F::EnterInitializationMode,
    F::ExitInitializationMode,
    F::EnterEventMode,
    F::NewDiscreteStates,
    F::EnterContinuousTimeMode,
    F::CompletedIntegratorStep,
    F::SetTime,
    F::SetContinuousStates,
    F::GetContinuousStates,
    F::GetDerivatives,
    F::GetEventIndicators,
    F::GetNominals,
    F::GetReal,
    F::SetForce,
    F::DirectionalDerivative,
    F::GetFmuState,
    F::SetFmuState,
    F::Terminate,
    F::Reset,
    F::DoStep,
];

/// What the fuzzer knows of the instance.
#[derive(Debug, Clone, Copy)]
struct Shadow {
    state: State,
    x: [f64; 2],
    force: f64,
}

struct MeFuzz {
    lib: Fmi2Binding,
    c: fmi2Component,
    rng: Rng,
    shadow: Shadow,
    /// FMU states taken, with the shadow at that moment.
    saved: Vec<(fmi2FMUstate, Shadow)>,
    problems: Vec<String>,
    n: u64,
    /// Calls by status: OK, Warning, Discard, Error.
    statuses: [u64; 4],
}

impl MeFuzz {
    fn problem(&mut self, f: F, what: String) {
        if self.problems.len() < 20 {
            self.problems.push(format!(
                "call #{} {f:?} in {}: {what}",
                self.n, self.shadow.state
            ));
        }
    }

    fn pick(&mut self) -> F {
        if self.rng.chance(0.25) {
            return *self.rng.pick(&ALL);
        }
        // mostly what the state leads on to, so that every state is visited often
        let table: &[F] = match self.shadow.state {
            State::Instantiated => &[
                F::SetupExperiment,
                F::EnterInitializationMode,
                F::GetNominals,
            ],
            State::InitializationMode => &[
                F::ExitInitializationMode,
                F::GetContinuousStates,
                F::GetReal,
            ],
            State::EventMode => &[
                F::NewDiscreteStates,
                F::EnterContinuousTimeMode,
                F::GetDerivatives,
                F::SetForce,
            ],
            State::ContinuousTimeMode => &[
                F::SetTime,
                F::SetContinuousStates,
                F::SetContinuousStates,
                F::GetDerivatives,
                F::GetDerivatives,
                F::GetContinuousStates,
                F::CompletedIntegratorStep,
                F::GetReal,
                F::SetForce,
                F::DirectionalDerivative,
                F::GetFmuState,
                F::SetFmuState,
                F::EnterEventMode,
            ],
            _ => &[F::Reset, F::GetDerivatives, F::SetFmuState],
        };
        *self.rng.pick(table)
    }

    /// One call; returns its status and whether it was legal in the shadow's state.
    fn turn(&mut self) {
        let f = self.pick();
        let legal = f
            .call()
            .allowed_in(Interface::ModelExchange, self.shadow.state);
        let before = self.shadow;
        let lib = &self.lib;
        let c = self.c;
        let mut expect_ok = legal;
        let mut may_discard = false;
        let mut next = self.shadow;
        // SAFETY (every call below): `c` is a live instance of this library; every array has
        // the length passed with it.
        let status = unsafe {
            match f {
                F::SetupExperiment => lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
                F::EnterInitializationMode => {
                    next.state = State::InitializationMode;
                    lib.fmi2EnterInitializationMode(c)
                }
                F::ExitInitializationMode => {
                    next.state = State::EventMode;
                    lib.fmi2ExitInitializationMode(c)
                }
                F::EnterEventMode => {
                    next.state = State::EventMode;
                    lib.fmi2EnterEventMode(c)
                }
                F::NewDiscreteStates => {
                    let mut info: fmi2EventInfo = std::mem::zeroed();
                    info.newDiscreteStatesNeeded = 7;
                    let s = lib.fmi2NewDiscreteStates(c, &mut info);
                    if s == OK
                        && (info.newDiscreteStatesNeeded != 0 || info.nextEventTimeDefined != 0)
                    {
                        self.problems.push(format!(
                            "call #{}: an event iteration asks for more",
                            self.n
                        ));
                    }
                    s
                }
                F::EnterContinuousTimeMode => {
                    next.state = State::ContinuousTimeMode;
                    lib.fmi2EnterContinuousTimeMode(c)
                }
                F::CompletedIntegratorStep => {
                    let (mut e, mut t): (fmi2Boolean, fmi2Boolean) = (5, 5);
                    let s = lib.fmi2CompletedIntegratorStep(c, 1, &mut e, &mut t);
                    if (s == OK || s == WARNING) && (e != 0 || t != 0) {
                        self.problems
                            .push(format!("call #{}: a step asks for an event", self.n));
                    }
                    s
                }
                F::SetTime => {
                    let t = if self.rng.chance(0.8) {
                        self.rng.uniform(0.0, 1e-3)
                    } else {
                        weird_real(&mut self.rng)
                    };
                    expect_ok &= t.is_finite() && t >= 0.0;
                    lib.fmi2SetTime(c, t)
                }
                F::SetContinuousStates => {
                    let n = if self.rng.chance(0.9) {
                        2
                    } else {
                        self.rng.below(4)
                    };
                    let mut x = [0.0; 4];
                    for v in x.iter_mut() {
                        *v = if self.rng.chance(0.85) {
                            self.rng.uniform(-1.1, 1.1) * X_LIMIT
                        } else {
                            weird_real(&mut self.rng)
                        };
                    }
                    x[1] *= 1e5; // a velocity
                    let ok = n == 2 && x[..2].iter().all(|v| v.is_finite());
                    expect_ok &= ok;
                    if ok {
                        next.x = [x[0], x[1]];
                    }
                    lib.fmi2SetContinuousStates(c, x.as_ptr(), n)
                }
                F::GetContinuousStates => {
                    let mut x = [f64::NAN; 2];
                    let s = lib.fmi2GetContinuousStates(c, x.as_mut_ptr(), 2);
                    if s == OK && x.map(f64::to_bits) != self.shadow.x.map(f64::to_bits) {
                        self.problems.push(format!(
                            "call #{}: states read {x:?}, set {:?}",
                            self.n, self.shadow.x
                        ));
                    }
                    s
                }
                F::GetDerivatives => {
                    let mut dx = [f64::NAN; 2];
                    let s = lib.fmi2GetDerivatives(c, dx.as_mut_ptr(), 2);
                    let [x, v] = self.shadow.x;
                    // within the range, with a force and a velocity of a sane size: computed
                    // (beyond, the acceleration may overflow: refused too)
                    let sane = x.abs() < 0.999 * X_LIMIT
                        && self.shadow.force.abs() < 1e3
                        && v.abs() < 1e200;
                    may_discard = !sane;
                    if s == OK
                        && !(dx.iter().all(|d| d.is_finite()) && dx[0].to_bits() == v.to_bits())
                    {
                        self.problems.push(format!(
                            "call #{}: derivatives {dx:?} at {:?}",
                            self.n, self.shadow.x
                        ));
                    }
                    s
                }
                F::GetEventIndicators => {
                    let n = self.rng.below(2);
                    expect_ok &= n == 0;
                    let mut z = [0.0];
                    lib.fmi2GetEventIndicators(c, z.as_mut_ptr(), n)
                }
                F::GetNominals => {
                    let mut x = [f64::NAN; 2];
                    let s = lib.fmi2GetNominalsOfContinuousStates(c, x.as_mut_ptr(), 2);
                    if s == OK && !x.iter().all(|v| v.is_finite() && *v > 0.0) {
                        self.problems
                            .push(format!("call #{}: nominals {x:?}", self.n));
                    }
                    s
                }
                F::GetReal => {
                    let vrs: Vec<fmi2ValueReference> = Plant::VARIABLES
                        .iter()
                        .filter(|v| v.kind == fmi2_slave::Kind::Real)
                        .map(|v| v.vr)
                        .collect();
                    let mut out = vec![f64::NAN; vrs.len()];
                    let s = lib.fmi2GetReal(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                    // outputs of x beyond the range, and an acceleration that overflows, are
                    // refused
                    expect_ok = false;
                    if s == OK && !out.iter().all(|v| v.is_finite()) {
                        self.problems
                            .push(format!("call #{}: GetReal {out:?}", self.n));
                    }
                    s
                }
                F::SetForce => {
                    let force = if self.rng.chance(0.9) {
                        self.rng.uniform(-1e-3, 1e-3)
                    } else {
                        weird_real(&mut self.rng)
                    };
                    expect_ok &= force.is_finite();
                    if force.is_finite() {
                        next.force = force;
                    }
                    lib.fmi2SetReal(c, [1u32].as_ptr(), 1, &force)
                }
                F::DirectionalDerivative => {
                    let unknowns = [8u32, 9, 2, 3, 4, 5, 6, 7];
                    let knowns = [2u32, 3, 1];
                    let seeds = [1.0, -0.5, 2.0];
                    let mut out = [f64::NAN; 8];
                    let s = lib.fmi2GetDirectionalDerivative(
                        c,
                        unknowns.as_ptr(),
                        8,
                        knowns.as_ptr(),
                        3,
                        seeds.as_ptr(),
                        out.as_mut_ptr(),
                    );
                    expect_ok = false; // beyond the range, or at the crank's dead centre
                    if s == OK && !out.iter().all(|v| v.is_finite()) {
                        self.problems
                            .push(format!("call #{}: directional derivatives {out:?}", self.n));
                    }
                    s
                }
                F::GetFmuState => {
                    let mut s: fmi2FMUstate = null_mut();
                    let status = lib.fmi2GetFMUstate(c, &mut s);
                    if status == OK {
                        if self.saved.len() < 8 {
                            self.saved.push((s, self.shadow));
                        } else {
                            lib.fmi2FreeFMUstate(c, &mut s);
                        }
                    }
                    status
                }
                F::SetFmuState => {
                    if self.saved.is_empty() {
                        return;
                    }
                    let i = self.rng.below(self.saved.len());
                    let (s, then) = self.saved[i];
                    next = then;
                    lib.fmi2SetFMUstate(c, s)
                }
                F::Terminate => {
                    next.state = State::Terminated;
                    lib.fmi2Terminate(c)
                }
                F::Reset => {
                    next = Shadow {
                        state: State::Instantiated,
                        x: [0.0, 0.0],
                        force: 0.0,
                    };
                    lib.fmi2Reset(c)
                }
                F::DoStep => lib.fmi2DoStep(c, 0.0, 1e-8, 1),
            }
        };
        let allowed = if legal && expect_ok {
            [OK, WARNING].contains(&status) || (may_discard && status == DISCARD)
        } else if legal {
            // legal in this state; the arguments or the state of the model decide
            [OK, WARNING, ERROR].contains(&status) || (may_discard && status == DISCARD)
        } else {
            status == ERROR
        };
        if !allowed {
            self.problem(
                f,
                format!("status {status} (legal {legal}, due OK {expect_ok})"),
            );
        }
        self.statuses[(status as usize).min(3)] += 1;
        if status == OK || status == WARNING {
            self.shadow = next;
        } else {
            self.shadow = before;
        }
        self.n += 1;
    }
}

#[test]
fn model_exchange_call_sequences_through_the_c_abi() {
    let seed = std::env::var("ABI_FUZZ_ME_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x3e_2010_1924_u64);
    let calls: u64 = std::env::var("ABI_FUZZ_ME_CALLS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let lib = load("compliant_mechanism");
    let guid = CString::new(Plant::GUID).expect("GUID");
    // SAFETY: valid strings; NULL callbacks are allowed.
    let c = unsafe {
        lib.fmi2Instantiate(
            c"me-fuzz".as_ptr(),
            fmi2::fmi2Type_fmi2ModelExchange,
            guid.as_ptr(),
            null(),
            null(),
            0,
            0,
        )
    };
    assert!(
        !c.is_null(),
        "fmi2Instantiate refused fmi2ModelExchange for the plant"
    );
    let mut fuzz = MeFuzz {
        lib,
        c,
        rng: Rng::new(seed),
        shadow: Shadow {
            state: State::Instantiated,
            x: [0.0, 0.0],
            force: 0.0,
        },
        saved: Vec::new(),
        problems: Vec::new(),
        n: 0,
        statuses: [0; 4],
    };
    let mut visited = Vec::new();
    for _ in 0..calls {
        fuzz.turn();
        if !visited.contains(&fuzz.shadow.state) {
            visited.push(fuzz.shadow.state);
        }
    }
    for (mut s, _) in std::mem::take(&mut fuzz.saved) {
        // SAFETY: states this instance handed out.
        assert_eq!(unsafe { fuzz.lib.fmi2FreeFMUstate(c, &mut s) }, OK);
    }
    // SAFETY: the instance, freed once.
    unsafe { fuzz.lib.fmi2FreeInstance(c) };
    let [ok, warning, discard, error] = fuzz.statuses;
    println!(
        "model exchange: {calls} calls (seed {seed}): {ok} OK, {warning} Warning, {discard} Discard, {error} Error"
    );
    for s in [
        State::Instantiated,
        State::InitializationMode,
        State::EventMode,
        State::ContinuousTimeMode,
        State::Terminated,
    ] {
        assert!(visited.contains(&s), "never reached {s}");
    }
    assert!(
        ok > calls / 3 && discard > 0 && error > 0,
        "{:?}",
        fuzz.statuses
    );
    assert!(
        fuzz.problems.is_empty(),
        "seed {seed}: {} problem(s):\n{}",
        fuzz.problems.len(),
        fuzz.problems.join("\n")
    );
}
