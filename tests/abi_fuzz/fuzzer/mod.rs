//! The fuzzer: what it holds (both FMUs' shadows, the generator, the trace of the last calls, the
//! broken properties found), the bookkeeping around every call (`before`, `after`), the checks
//! of a status against what the state and the arguments imply (`expect`), the choice of the next
//! call (`turn`, `call`, `guided`), and the rounds (`start_round`, `finish`). The calls
//! themselves, by family, are the submodules.

mod fmu_states;
mod life_cycle;
mod other_calls;
mod report;
mod stepping;
mod variables;

use crate::rng::Rng;
use crate::rules::{
    DISCARD, ERROR, FATAL, FUNCS, Func, Func as F, OK, STATUS_NAMES, allowed_everywhere,
    allowed_somewhere, exact, show_states,
};
use crate::shadow::Side;
use fmi2_slave::fmi::fmi2::binding::{fmi2CallbackFunctions, fmi2Status};
use fmi2_slave::state::State;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// Progress, for the watchdog: the number of calls made and the function being called.
pub static PROGRESS: AtomicU64 = AtomicU64::new(0);
pub static CURRENT: AtomicU64 = AtomicU64::new(0);
pub static DONE: AtomicBool = AtomicBool::new(false);
pub static SEED: AtomicU64 = AtomicU64::new(0);

const MAX_INSTANCES: usize = 5;
const MAX_SNAPSHOTS: usize = 24;
const MAX_BLOBS: usize = 24;
const MAX_HUGE_STEPS: u32 = 6;

/// A broken property, as first seen.
pub struct Violation {
    kind: String,
    pub text: String,
    pub repeats: u64,
}

/// The FMUs fuzzed: the plant (side 0, the only one with Model Exchange), the controller and
/// the actuator.
pub const SIDES: usize = 3;

pub struct Fuzzer {
    pub rng: Rng,
    pub seed: u64,
    pub sides: [Side; SIDES],
    pub functions: Box<fmi2CallbackFunctions>,
    pub trace: VecDeque<String>,
    pub trace_all: bool,
    pub violations: Vec<Violation>,
    pub total_calls: u64,
    /// The instance the current call is made on, for the trace.
    pub current: Option<usize>,
}

impl Fuzzer {
    /// Another FMU than side k's (for foreign GUIDs, states and bytes).
    fn other(k: usize) -> usize {
        (k + 1) % SIDES
    }

    fn who(&self, k: usize) -> String {
        let label = self.sides[k].label;
        match self.current {
            Some(id) => format!("{label}#{id}"),
            None => label.to_string(),
        }
    }

    fn before(&mut self, k: usize, f: Func, what: &str) {
        let n = self.total_calls;
        if self.trace_all {
            eprintln!("#{n} {} {}: {what}", self.who(k), f.name());
        }
        CURRENT.store((k * FUNCS.len() + f.index()) as u64, Ordering::Relaxed);
        PROGRESS.store(n, Ordering::Relaxed);
    }

    /// Books a call: histogram, slowest calls, trace; checks the status is a real one.
    fn after(&mut self, k: usize, f: Func, status: fmi2Status, elapsed: Duration, what: String) {
        self.total_calls += 1;
        let side = &mut self.sides[k];
        side.calls += 1;
        side.histogram[f.index()][(status as usize).min(6)] += 1;
        let line = format!(
            "#{} {}{} {}: {what} -> {}",
            self.total_calls - 1,
            side.label,
            self.current.map_or(String::new(), |id| format!("#{id}")),
            f.name(),
            STATUS_NAMES[(status as usize).min(6)]
        );
        if elapsed > Duration::from_millis(10) {
            side.slow_calls[f.index()] += 1;
        }
        if side.slowest.len() < 3 || elapsed > side.slowest[2].0 {
            side.slowest.push((elapsed, line.clone()));
            side.slowest.sort_by_key(|s| std::cmp::Reverse(s.0));
            side.slowest.truncate(3);
        }
        if self.trace.len() == 40 {
            self.trace.pop_front();
        }
        self.trace.push_back(line);
        if status > FATAL {
            self.violation(format!(
                "status {status} is not an fmi2Status an FMU may return"
            ));
        } else if status == FATAL {
            self.violation("fmi2Fatal: the FMU caught a panic".into());
        } else if status == DISCARD && f != F::DoStep {
            self.violation(format!("{} returned fmi2Discard", f.name()));
        }
    }

    /// Records a broken property: the first of each kind with the calls before it, the others
    /// counted (kinds differ in their text, numbers aside).
    pub(super) fn violation(&mut self, message: String) {
        let kind: String = message
            .chars()
            .map(|c| if c.is_ascii_digit() { '#' } else { c })
            .collect();
        if let Some(v) = self.violations.iter_mut().find(|v| v.kind == kind) {
            v.repeats += 1;
            return;
        }
        let mut text = format!(
            "seed {} call #{}: {message}",
            self.seed,
            self.total_calls.saturating_sub(1)
        );
        if self.violations.len() < 12 {
            text.push_str("\n    last calls:");
            for line in self.trace.iter().rev().take(12).rev() {
                text.push_str("\n      ");
                text.push_str(line);
            }
        }
        self.violations.push(Violation {
            kind,
            text,
            repeats: 0,
        });
    }

    /// Checks a status against what the arguments and the state imply.
    fn expect(
        &mut self,
        f: Func,
        status: fmi2Status,
        states: u8,
        must_fail: bool,
        must_pass: bool,
    ) {
        let illegal = !allowed_somewhere(f, states);
        if (illegal || must_fail) && status != ERROR && status != FATAL {
            self.violation(format!(
                "{} returned {} where fmi2Error was due ({}; state {})",
                f.name(),
                STATUS_NAMES[(status as usize).min(6)],
                if illegal {
                    "not allowed in this state"
                } else {
                    "invalid arguments"
                },
                show_states(states)
            ));
        } else if must_pass && allowed_everywhere(f, states) && !must_fail && status != OK {
            self.violation(format!(
                "{} returned {} where fmi2OK was due (state {})",
                f.name(),
                STATUS_NAMES[(status as usize).min(6)],
                show_states(states)
            ));
        }
    }

    /// One step of the run on side `k`.
    pub fn turn(&mut self, k: usize) {
        self.current = None;
        let n = self.sides[k].insts.len();
        if n == 0 {
            let valid = self.rng.chance(0.85);
            return self.instantiate(k, valid);
        }
        let r = self.rng.below(1000);
        if r < 8 && n < MAX_INSTANCES {
            let valid = self.rng.chance(0.6);
            self.instantiate(k, valid);
        } else if r < 12 {
            let i = self.rng.below(n);
            self.free_instance(k, i);
        } else if r < 18 {
            self.null_instance(k);
        } else {
            let i = self.rng.below(n);
            self.call(k, i);
        }
    }

    /// A call on instance `i` of side `k`, chosen by the state (mostly) or at random.
    fn call(&mut self, k: usize, i: usize) {
        self.current = Some(self.sides[k].insts[i].id);
        let (states, expensive) = {
            let inst = &self.sides[k].insts[i];
            (inst.states, inst.expensive)
        };
        let f = if self.rng.chance(0.8) {
            self.guided(k, states, expensive)
        } else {
            *self.rng.pick(&FUNCS)
        };
        match f {
            F::GetTypesPlatform | F::GetVersion => self.platform(k, f),
            F::Instantiate => {
                if self.sides[k].insts.len() < MAX_INSTANCES {
                    let valid = self.rng.chance(0.7);
                    self.instantiate(k, valid);
                }
            }
            F::FreeInstance => self.free_instance(k, i),
            F::SetDebugLogging => self.set_debug_logging(k, i),
            F::SetupExperiment => self.setup_experiment(k, i),
            F::EnterInitializationMode
            | F::ExitInitializationMode
            | F::Terminate
            | F::Reset
            | F::CancelStep => self.simple(k, i, f),
            F::GetReal | F::GetInteger | F::GetBoolean | F::GetString => self.get(k, i, f),
            F::SetReal | F::SetInteger | F::SetBoolean | F::SetString => self.set(k, i, f),
            F::GetFmuState => self.get_fmu_state(k, i),
            F::SetFmuState => self.set_fmu_state(k, i),
            F::FreeFmuState => self.free_fmu_state(k, i),
            F::SerializedFmuStateSize | F::SerializeFmuState => self.serialize(k, i, f),
            F::DeSerializeFmuState => self.deserialize(k, i),
            F::GetDirectionalDerivative
            | F::SetRealInputDerivatives
            | F::GetRealOutputDerivatives => self.derivatives(k, i, f),
            F::DoStep => self.do_step(k, i),
            F::GetStatus
            | F::GetRealStatus
            | F::GetIntegerStatus
            | F::GetBooleanStatus
            | F::GetStringStatus => self.status(k, i, f),
            F::EnterEventMode
            | F::NewDiscreteStates
            | F::EnterContinuousTimeMode
            | F::CompletedIntegratorStep
            | F::SetTime
            | F::SetContinuousStates
            | F::GetDerivatives
            | F::GetEventIndicators
            | F::GetContinuousStates
            | F::GetNominalsOfContinuousStates => {
                // A Co-Simulation-only FMU (the controller) does not export them.
                if self.sides[k].model_exchange {
                    self.model_exchange(k, i, f)
                }
            }
        }
    }

    fn guided(&mut self, k: usize, states: u8, expensive: bool) -> Func {
        let controller = k == 1;
        let table: &[(Func, f64)] = match exact(states) {
            Some(State::Instantiated) => &[
                (F::SetReal, 6.0),
                (F::SetInteger, 2.0),
                (F::SetBoolean, 1.0),
                (F::SetString, if controller { 3.0 } else { 0.3 }),
                (F::SetupExperiment, 3.0),
                (F::EnterInitializationMode, 5.0),
                (F::SetDebugLogging, 1.0),
                (F::GetFmuState, 0.5),
                (F::Reset, 0.3),
            ],
            Some(State::InitializationMode) => &[
                (F::SetReal, 4.0),
                (F::SetInteger, 1.0),
                (F::SetString, if controller { 1.0 } else { 0.1 }),
                (F::GetReal, 3.0),
                (F::GetInteger, 1.0),
                (F::GetBoolean, 0.5),
                (F::GetString, 0.5),
                (F::ExitInitializationMode, 6.0),
                (F::GetFmuState, 0.5),
                (F::Reset, 0.5),
            ],
            Some(State::StepComplete) if expensive => &[
                (F::DoStep, 0.3),
                (F::Reset, 3.0),
                (F::GetReal, 1.0),
                (F::FreeInstance, 0.5),
            ],
            Some(State::StepComplete) => &[
                (F::DoStep, 30.0),
                (F::SetReal, 12.0),
                (F::GetReal, 10.0),
                (F::GetInteger, 0.5),
                (F::GetBoolean, 0.5),
                (F::GetString, 0.5),
                (F::GetRealStatus, 1.0),
                (F::GetBooleanStatus, 0.5),
                (F::GetFmuState, 2.0),
                (F::SetFmuState, 1.0),
                (F::FreeFmuState, 1.0),
                (F::SerializeFmuState, 1.0),
                (F::SerializedFmuStateSize, 0.3),
                (F::DeSerializeFmuState, 1.5),
                (F::Terminate, 0.3),
                (F::Reset, 0.3),
                (F::SetDebugLogging, 0.2),
                (F::GetDirectionalDerivative, 1.0),
                (F::GetDerivatives, 0.2),
                (F::SetTime, 0.2),
            ],
            Some(State::StepFailed) => &[
                (F::GetReal, 3.0),
                (F::GetRealStatus, 3.0),
                (F::Reset, 3.0),
                (F::Terminate, 2.0),
                (F::SetFmuState, 2.0),
                (F::GetFmuState, 1.0),
                (F::DoStep, 0.5),
            ],
            Some(State::Terminated) => &[
                (F::GetReal, 2.0),
                (F::Reset, 3.0),
                (F::FreeInstance, 1.0),
                (F::SetFmuState, 1.0),
                (F::GetFmuState, 0.5),
            ],
            Some(State::Error) => &[
                (F::Reset, 3.0),
                (F::FreeInstance, 1.0),
                (F::GetReal, 2.0),
                (F::SetFmuState, 1.0),
            ],
            Some(State::Fatal) => &[(F::FreeInstance, 1.0)],
            // Model Exchange states: these instances are Co-Simulation ones
            Some(State::EventMode | State::ContinuousTimeMode) => &[(F::Reset, 1.0)],
            None => &[(F::GetRealStatus, 3.0), (F::Reset, 1.0), (F::GetReal, 1.0)],
        };
        let weights: Vec<f64> = table.iter().map(|(_, w)| *w).collect();
        table[self.rng.weighted(&weights)].0
    }

    /// Starts a round that depends on nothing but its seed (every instance and state of the
    /// previous round is freed by then).
    pub fn start_round(&mut self, seed: u64) {
        self.seed = seed;
        self.rng = Rng::new(seed);
        self.total_calls = 0;
        self.trace.clear();
        for side in &mut self.sides {
            side.blobs.clear();
            side.huge_steps = 0;
        }
        SEED.store(seed, Ordering::Relaxed);
    }

    /// Frees everything that is left, through the FMUs themselves.
    pub fn finish(&mut self) {
        for k in 0..SIDES {
            while !self.sides[k].insts.is_empty() {
                self.free_instance(k, 0);
            }
            if self.sides[k].snaps.is_empty() {
                continue;
            }
            self.instantiate(k, true);
            let i = self.sides[k].insts.len() - 1;
            let c = self.sides[k].insts[i].c;
            for mut snap in std::mem::take(&mut self.sides[k].snaps) {
                // SAFETY: a live instance and a live state of this FMU.
                let status = unsafe { self.sides[k].lib.fmi2FreeFMUstate(c, &mut snap.ptr) };
                if status != OK || !snap.ptr.is_null() {
                    self.violation(format!("freeing an FMU state at the end: status {status}"));
                }
            }
            self.free_instance(k, i);
        }
    }
}
