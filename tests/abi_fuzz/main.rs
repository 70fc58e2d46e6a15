//! Random call sequences through the C ABI of both FMU shared libraries
//! (`target/release/libcompliant_mechanism.so`, `target/release/libfeedback_linearizing_controller.so`,
//! loaded with the `fmi` crate's raw `Fmi2Binding`).
//!
//! Every exported function is called, in legal and illegal order, with valid, unknown and huge
//! value references, NaN/±inf/huge/tiny/negative/zero/normal values, right and wrong
//! communication points and step sizes, profile texts in the grammar and garbage (also not
//! UTF-8), NULL pointers and nvr = 0, FMU states got, set, freed, serialized and deserialized
//! from exact, truncated, bit-flipped, re-checksummed and foreign bytes, reset, terminate and
//! free at random points, several instances of both FMUs alive at once. The generator is a
//! seeded xorshift; a run is 3 rounds (seeds S, S+1, S+2) of 10^5 calls per FMU each, and every
//! round depends on its seed only, so each is reproducible alone:
//!
//! ```text
//! ABI_FUZZ_SEED=<u64> ABI_FUZZ_ROUNDS=1 ABI_FUZZ_CALLS=<per FMU> ABI_FUZZ_TRACE=1 ABI_FUZZ_LOG=1 \
//!     cargo test --release --test abi_fuzz random -- --nocapture
//! ```
//!
//! (`ABI_FUZZ_TRACE=1` prints every call before it is made, for a crash; `ABI_FUZZ_LOG=1` prints
//! what the FMUs log; `FMU_LIB_DIR` points at another folder with the two libraries.) A call that
//! does not return within 30 s aborts the run with its seed and number.
//!
//! Checked, besides "no crash, no hang": every status is one of fmi2OK..fmi2Fatal and never
//! fmi2Fatal (a caught panic); a call the instance's life-cycle state does not allow, an unknown
//! value reference, a non-finite Real, setting an output or a fixed parameter after
//! initialization, a bad step, a NULL array with nvr > 0, a foreign or NULL FMU state and corrupted
//! state bytes all return fmi2Error; nvr = 0 is fmi2OK wherever the call is allowed; every Real read
//! with fmi2OK is finite (outputs too), every Integer/Boolean is in its declared range, the profile
//! reads back as set; a refused set keeps the previous value and leaves every getter finite; the
//! time reported by `fmi2GetRealStatus` is the one the master drove; an FMU state restores the
//! life-cycle state and time it was taken at; serialized bytes are accepted by the same decoder in
//! the Rust library, and the shared library and the Rust library agree on every deserialized
//! byte string.

#[path = "../common/mod.rs"]
mod common;

use common::load;

use compliant_mechanism::Plant;
use feedback_linearizing_controller::Controller;
use fmi2_slave::fmi::fmi2::binding::{
    self as fmi2, Fmi2Binding, fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component,
    fmi2FMUstate, fmi2Integer, fmi2Real, fmi2Status, fmi2String, fmi2ValueReference,
};
use fmi2_slave::instance::Instance;
use fmi2_slave::state::{Call, State};
use fmi2_slave::{Causality, Kind, Model, ModelError, Start, Variability, Variable};
use std::collections::VecDeque;
use std::ffi::{CStr, CString, c_char};

use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// Loading the shared libraries.

// ---------------------------------------------------------------------------------------------
// The generator: xorshift64*, seeded.

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        // One splitmix64 round, so that small seeds start from well-mixed states.
        let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        Rng((z ^ (z >> 31)) | 1)
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit()).exp()
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
    /// An index drawn with the given weights.
    fn weighted(&mut self, weights: &[f64]) -> usize {
        let total: f64 = weights.iter().sum();
        let mut x = self.unit() * total;
        for (i, w) in weights.iter().enumerate() {
            if x < *w {
                return i;
            }
            x -= w;
        }
        weights.len() - 1
    }
}

// ---------------------------------------------------------------------------------------------
// Logging: the C logger of fmi-sys formats the variadic call and hands the text to the `log`
// crate; this counts what arrives.

static MESSAGES: [AtomicU64; 6] = [const { AtomicU64::new(0) }; 6];

struct CountingLog;

impl log::Log for CountingLog {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, record: &log::Record) {
        MESSAGES[record.level() as usize].fetch_add(1, Ordering::Relaxed);
        if ECHO_LOG.load(Ordering::Relaxed) {
            eprintln!(
                "  log [{}] {}: {}",
                record.target(),
                record.level(),
                record.args()
            );
        }
    }
    fn flush(&self) {}
}

static COUNTING_LOG: CountingLog = CountingLog;
/// `ABI_FUZZ_LOG=1`: also print every message.
static ECHO_LOG: AtomicBool = AtomicBool::new(false);

// ---------------------------------------------------------------------------------------------
// The functions, the life-cycle states and the shadow of an instance.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Func {
    GetTypesPlatform,
    GetVersion,
    Instantiate,
    FreeInstance,
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    SetReal,
    GetInteger,
    SetInteger,
    GetBoolean,
    SetBoolean,
    GetString,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeSerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

use Func as F;

const FUNCS: [Func; 34] = [
    F::GetTypesPlatform,
    F::GetVersion,
    F::Instantiate,
    F::FreeInstance,
    F::SetDebugLogging,
    F::SetupExperiment,
    F::EnterInitializationMode,
    F::ExitInitializationMode,
    F::Terminate,
    F::Reset,
    F::GetReal,
    F::SetReal,
    F::GetInteger,
    F::SetInteger,
    F::GetBoolean,
    F::SetBoolean,
    F::GetString,
    F::SetString,
    F::GetFmuState,
    F::SetFmuState,
    F::FreeFmuState,
    F::SerializedFmuStateSize,
    F::SerializeFmuState,
    F::DeSerializeFmuState,
    F::GetDirectionalDerivative,
    F::SetRealInputDerivatives,
    F::GetRealOutputDerivatives,
    F::DoStep,
    F::CancelStep,
    F::GetStatus,
    F::GetRealStatus,
    F::GetIntegerStatus,
    F::GetBooleanStatus,
    F::GetStringStatus,
];

impl Func {
    fn index(self) -> usize {
        FUNCS.iter().position(|f| *f == self).expect("listed")
    }
    fn name(self) -> String {
        let debug = format!("{self:?}").replace("FmuState", "FMUstate");
        format!("fmi2{debug}")
    }
    /// The row of the state table that governs the function (None: allowed everywhere).
    fn call(self) -> Option<Call> {
        Some(match self {
            F::GetTypesPlatform | F::GetVersion | F::Instantiate => return None,
            F::FreeInstance => Call::FreeInstance,
            F::SetDebugLogging => Call::SetDebugLogging,
            F::SetupExperiment => Call::SetupExperiment,
            F::EnterInitializationMode => Call::EnterInitializationMode,
            F::ExitInitializationMode => Call::ExitInitializationMode,
            F::Terminate => Call::Terminate,
            F::Reset => Call::Reset,
            F::GetReal | F::GetInteger | F::GetBoolean | F::GetString => Call::Get,
            F::SetReal | F::SetInteger | F::SetBoolean | F::SetString => Call::Set,
            F::GetFmuState
            | F::SetFmuState
            | F::FreeFmuState
            | F::SerializedFmuStateSize
            | F::SerializeFmuState
            | F::DeSerializeFmuState => Call::FmuState,
            F::GetDirectionalDerivative => Call::GetDirectionalDerivative,
            F::SetRealInputDerivatives => Call::SetRealInputDerivatives,
            F::GetRealOutputDerivatives => Call::GetRealOutputDerivatives,
            F::DoStep => Call::DoStep,
            F::CancelStep => Call::CancelStep,
            F::GetStatus
            | F::GetRealStatus
            | F::GetIntegerStatus
            | F::GetBooleanStatus
            | F::GetStringStatus => Call::GetStatus,
        })
    }
}

const STATES: [State; 7] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepFailed,
    State::Terminated,
    State::Error,
    State::Fatal,
];

fn bit(s: State) -> u8 {
    1 << STATES.iter().position(|x| *x == s).expect("listed")
}

/// Every state an FMU state can hold.
const SAVABLE: u8 = 0b0011_1111;

fn exact(states: u8) -> Option<State> {
    (states.count_ones() == 1).then(|| STATES[states.trailing_zeros() as usize])
}

fn allowed_somewhere(f: Func, states: u8) -> bool {
    match f.call() {
        None => true,
        Some(call) => STATES
            .iter()
            .any(|s| states & bit(*s) != 0 && call.allowed_in(*s)),
    }
}

fn allowed_everywhere(f: Func, states: u8) -> bool {
    match f.call() {
        None => true,
        Some(call) => STATES
            .iter()
            .all(|s| states & bit(*s) == 0 || call.allowed_in(*s)),
    }
}

fn show_states(states: u8) -> String {
    let names: Vec<String> = STATES
        .iter()
        .filter(|s| states & bit(**s) != 0)
        .map(|s| s.to_string())
        .collect();
    names.join("|")
}

const OK: fmi2Status = fmi2::fmi2Status_fmi2OK;
const WARNING: fmi2Status = fmi2::fmi2Status_fmi2Warning;
const DISCARD: fmi2Status = fmi2::fmi2Status_fmi2Discard;
const ERROR: fmi2Status = fmi2::fmi2Status_fmi2Error;
const FATAL: fmi2Status = fmi2::fmi2Status_fmi2Fatal;
const STATUS_NAMES: [&str; 7] = [
    "OK", "Warning", "Discard", "Error", "Fatal", "Pending", "other",
];

/// What the harness knows about one live instance.
struct Inst {
    c: fmi2Component,
    id: usize,
    /// The life-cycle states it may be in (a bit set over `STATES`).
    states: u8,
    /// Its time, when known.
    time: Option<f64>,
    /// The controller's profile text, when known.
    profile: Option<Vec<u8>>,
    /// Set up with a tolerance so tight, or with parameter values so odd, that a step may
    /// exhaust the integrator's budget: stepped rarely, so the run stays short.
    expensive: bool,
}

/// An FMU state handed out by the FMU, with what it holds (when known).
struct Snap {
    ptr: fmi2FMUstate,
    state: Option<State>,
    time: Option<f64>,
    expensive: bool,
}

/// One FMU under test and everything the harness keeps about it.
struct Side {
    label: &'static str,
    lib: Fmi2Binding,
    guid: CString,
    vars: &'static [Variable],
    categories: &'static [&'static str],
    validate: fn(&[u8]) -> Result<(), ModelError>,
    insts: Vec<Inst>,
    snaps: Vec<Snap>,
    blobs: Vec<Vec<u8>>,
    next_id: usize,
    calls: u64,
    histogram: Vec<[u64; 7]>,
    slowest: Vec<(Duration, String)>,
    /// Calls that took more than 10 ms, by function.
    slow_calls: Vec<u64>,
    huge_steps: u32,
    steps_ok: u64,
}

impl Side {
    fn new<M: Model>(label: &'static str, crate_name: &str) -> Side {
        Side {
            label,
            lib: load(crate_name),
            guid: CString::new(M::GUID).expect("GUID"),
            vars: M::VARIABLES,
            categories: M::LOG_CATEGORIES,
            validate: Instance::<M>::validate_state,
            insts: Vec::new(),
            snaps: Vec::new(),
            blobs: Vec::new(),
            next_id: 0,
            calls: 0,
            histogram: vec![[0; 7]; FUNCS.len()],
            slowest: Vec::new(),
            slow_calls: vec![0; FUNCS.len()],
            huge_steps: 0,
            steps_ok: 0,
        }
    }

    fn var(&self, vr: fmi2ValueReference) -> Option<&'static Variable> {
        self.vars.iter().find(|v| v.vr == vr)
    }
}

fn family(kind: Kind) -> Kind {
    match kind {
        Kind::Enumeration => Kind::Integer,
        k => k,
    }
}

/// May this variable be set in this (exactly known) state, by the FMI rules?
fn settable(v: &Variable, state: State) -> bool {
    let writable = matches!(v.causality, Causality::Input | Causality::Parameter)
        && v.variability != Variability::Constant;
    let after_init = state == State::StepComplete;
    writable
        && !(after_init
            && v.causality == Causality::Parameter
            && v.variability != Variability::Tunable)
}

// ---------------------------------------------------------------------------------------------
// Values.

fn start_real(v: &Variable) -> Option<f64> {
    match v.start {
        Some(Start::Real(x)) => Some(x),
        _ => None,
    }
}

/// A value the model should accept and stay in range with.
fn sensible_real(rng: &mut Rng, v: &Variable) -> f64 {
    let scaled = |rng: &mut Rng, range: f64| rng.uniform(-range, range);
    match v.name {
        "F" => scaled(rng, 2e-4),
        "x" | "x0" | "x_ref_in" => scaled(rng, 3e-5),
        "v" | "v0" | "v_ref_in" => scaled(rng, 0.5),
        "a_ref_in" => scaled(rng, 1e5),
        "Ki" => *rng.pick(&[0.0, 0.0, 1e12, 1e15]),
        _ => match start_real(v) {
            Some(s) if s != 0.0 => s * rng.uniform(0.95, 1.05),
            _ => 0.0,
        },
    }
}

fn weird_real(rng: &mut Rng) -> f64 {
    let special = [
        f64::NAN,
        -f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        -f64::MAX,
        f64::MIN_POSITIVE,
        5e-324,
        -5e-324,
        0.0,
        -0.0,
        1e300,
        -1e300,
        1e-300,
        -1.0,
        1.0,
        std::f64::consts::PI,
        1e-3,
        2.0,
    ];
    match rng.below(4) {
        0 => f64::from_bits(rng.next()),
        1 => rng.log_uniform(1e-30, 1e30) * if rng.chance(0.5) { -1.0 } else { 1.0 },
        _ => *rng.pick(&special),
    }
}

fn sensible_integer(rng: &mut Rng, v: &Variable) -> i32 {
    match v.name {
        "n_series" => 1 + rng.below(8) as i32,
        "n_parallel" => 1 + rng.below(16) as i32,
        "stiffness_model" => 1 + rng.below(3) as i32,
        "reference" => *rng.pick(&[1, 1, 1, 2]),
        _ => match v.start {
            Some(Start::Integer(i)) => i,
            _ => 1,
        },
    }
}

fn weird_integer(rng: &mut Rng) -> i32 {
    match rng.below(3) {
        0 => rng.next() as i32,
        _ => *rng.pick(&[0, -1, 4, 9, 100, i32::MIN, i32::MAX, i32::MIN + 1]),
    }
}

/// The values an Integer may read back as (None: no declared bound).
fn integer_ok(v: &Variable, x: i32) -> bool {
    match v.name {
        "n_series" | "n_parallel" => x >= 1,
        "stiffness_model" => (1..=3).contains(&x),
        "reference" => (1..=2).contains(&x),
        _ => true,
    }
}

const DURATIONS: [&str; 12] = [
    "10", "5", "0.5", "1e1", "20", ".5", "+2", "-3", "0", "1e400", "1e-30", "3.",
];
const TIME_UNITS: [&str; 9] = ["us", "µs", "μs", "ns", "ms", "s", "US", "xs", ""];
const ANGLES: [&str; 11] = [
    "60", "88.93", "10", "1.05", "90", "-10", "200", "0", "179.9", "1e3", "nan",
];
const ANGLE_UNITS: [&str; 6] = ["deg", "°", "rad", "DEG", "grad", ""];
const SHAPES: [&str; 16] = [
    "",
    "",
    "linear",
    "linear(0.2)",
    "linear(0.5)",
    "linear(0)",
    "linear(0.7)",
    "triangle(0.1)",
    "harmonic",
    "sine",
    "cycloidal",
    "cycloid",
    "poly345",
    "bogus",
    "linear(",
    "linear(0.2",
];

fn statement(rng: &mut Rng) -> String {
    let duration = |rng: &mut Rng| format!("{}{}", rng.pick(&DURATIONS), rng.pick(&TIME_UNITS));
    let angle = |rng: &mut Rng| format!("{}{}", rng.pick(&ANGLES), rng.pick(&ANGLE_UNITS));
    match rng.below(5) {
        0 | 1 => format!(
            "{} {} {} {} {}",
            rng.pick(&["rise", "fall", "move", "Rise", "rotate"]),
            duration(rng),
            rng.pick(&["to", "by", "to", "TO", "towards"]),
            angle(rng),
            rng.pick(&SHAPES)
        ),
        2 => format!("return {} {}", duration(rng), rng.pick(&SHAPES)),
        _ => format!("{} {}", rng.pick(&["dwell", "hold", "wait"]), duration(rng)),
    }
}

/// A profile text: mostly in the grammar (valid or nearly), sometimes garbage or not UTF-8.
fn profile_text(rng: &mut Rng) -> Vec<u8> {
    match rng.below(20) {
        0 => b"case1".to_vec(),
        1 => b" CASE2 ".to_vec(),
        2 => b"case3".to_vec(),
        3 => Vec::new(),
        4 => b"  \n ; # only a comment".to_vec(),
        5 => (0..rng.below(64))
            .map(|_| 1 + rng.below(255) as u8)
            .collect(),
        6 => {
            let mut t = statement(rng).into_bytes();
            let at = rng.below(t.len() + 1);
            t.insert(at, *rng.pick(&[0xff, 0xc3, 0x80, 0xe2]));
            t
        }
        7 => {
            // A long, valid profile.
            let n = 200 + rng.below(800);
            (0..n)
                .map(|k| {
                    if k % 2 == 0 {
                        "rise 1us to 80deg harmonic"
                    } else {
                        "return 1us"
                    }
                })
                .collect::<Vec<_>>()
                .join("; ")
                .into_bytes()
        }
        8..=11 => {
            b"dwell 2us; rise 10us to 60deg cycloidal; dwell 5us; return 10us harmonic".to_vec()
        }
        _ => {
            let n = 1 + rng.below(6);
            let mut text = String::new();
            for k in 0..n {
                if k > 0 {
                    const SEPARATORS: [&str; 5] = ["; ", "\n", ";", " ;\n# note\n", ";;"];
                    let separator: &&str = rng.pick(&SEPARATORS);
                    text.push_str(separator);
                }
                text.push_str(&statement(rng));
            }
            text.into_bytes()
        }
    }
}

/// A C string that owns bytes without NUL (NUL would end the text early anyway).
fn c_bytes(bytes: &[u8]) -> CString {
    CString::new(
        bytes
            .iter()
            .copied()
            .filter(|b| *b != 0)
            .collect::<Vec<u8>>(),
    )
    .expect("no NUL left")
}

// ---------------------------------------------------------------------------------------------
// State bytes: where the life-cycle state and the time sit (the documented frame of
// src/fmi2/bytes.rs: magic, u16 version, GUID as u32 length + bytes, u32 payload length, payload,
// u64 FNV-1a checksum; the instance's payload begins with the u32 state code and the f64 time).

fn payload_start(bytes: &[u8]) -> Option<usize> {
    let n = u32::from_le_bytes(bytes.get(10..14)?.try_into().ok()?) as usize;
    Some(14 + n + 4)
}

fn saved_state(bytes: &[u8]) -> (Option<State>, Option<f64>) {
    let Some(p) = payload_start(bytes) else {
        return (None, None);
    };
    let code = bytes
        .get(p..p + 4)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")));
    let time = bytes
        .get(p + 4..p + 12)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
    (code.and_then(State::from_code), time)
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Changes a few payload bytes and writes a matching checksum, so the bytes pass the frame and
/// reach the model's own decoding.
fn rechecksum_mutation(rng: &mut Rng, bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let (Some(p), true) = (payload_start(&b), b.len() > 8) else {
        return b;
    };
    let end = b.len() - 8;
    if p >= end {
        return b;
    }
    for _ in 0..1 + rng.below(3) {
        let at = p + rng.below(end - p);
        if rng.chance(0.5) && at + 8 <= end {
            let x = weird_real(rng);
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
        } else {
            b[at] = rng.next() as u8;
        }
    }
    let sum = fnv1a(&b[..end]);
    b[end..].copy_from_slice(&sum.to_le_bytes());
    b
}

// ---------------------------------------------------------------------------------------------
// The harness.

/// Progress, for the watchdog: the number of calls made and the function being called.
static PROGRESS: AtomicU64 = AtomicU64::new(0);
static CURRENT: AtomicU64 = AtomicU64::new(0);
static DONE: AtomicBool = AtomicBool::new(false);
static SEED: AtomicU64 = AtomicU64::new(0);

const MAX_INSTANCES: usize = 5;
const MAX_SNAPSHOTS: usize = 24;
const MAX_BLOBS: usize = 24;
const MAX_HUGE_STEPS: u32 = 6;

/// A broken property, as first seen.
struct Violation {
    kind: String,
    text: String,
    repeats: u64,
}

struct Fuzzer {
    rng: Rng,
    seed: u64,
    sides: [Side; 2],
    functions: Box<fmi2CallbackFunctions>,
    trace: VecDeque<String>,
    trace_all: bool,
    violations: Vec<Violation>,
    total_calls: u64,
    /// The instance the current call is made on, for the trace.
    current: Option<usize>,
}

impl Fuzzer {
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
    fn violation(&mut self, message: String) {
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

    // --- instances --------------------------------------------------------------------------

    fn instantiate(&mut self, k: usize, valid: bool) {
        let rng = &mut self.rng;
        let id = self.sides[k].next_id;
        let name = CString::new(format!("{}{id}", self.sides[k].label)).expect("name");
        let bad_name = c_bytes(b"inst\xff\xfe");
        let other = &self.sides[1 - k].guid;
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

    fn free_instance(&mut self, k: usize, i: usize) {
        let inst = self.sides[k].insts.swap_remove(i);
        self.current = Some(inst.id);
        let what = format!("instance {}", inst.id);
        self.before(k, F::FreeInstance, &what);
        let t0 = Instant::now();
        // SAFETY: a live instance of this library, freed once and forgotten.
        unsafe { self.sides[k].lib.fmi2FreeInstance(inst.c) };
        self.after(k, F::FreeInstance, OK, t0.elapsed(), what);
    }

    // --- the calls --------------------------------------------------------------------------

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
            None => &[(F::GetRealStatus, 3.0), (F::Reset, 1.0), (F::GetReal, 1.0)],
        };
        let weights: Vec<f64> = table.iter().map(|(_, w)| *w).collect();
        table[self.rng.weighted(&weights)].0
    }

    fn platform(&mut self, k: usize, f: Func) {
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

    fn set_debug_logging(&mut self, k: usize, i: usize) {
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

    fn setup_experiment(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let rng = &mut self.rng;
        let tol_defined = *rng.pick(&[0, 1, 1, 2]);
        let tolerance = if rng.chance(0.7) {
            *rng.pick(&[1e-9, 1e-6, 1e-10, 1e-4])
        } else {
            *rng.pick(&[0.0, -1e-6, f64::NAN, f64::INFINITY, 1.0, 0.5, 1e-14, 1e-300])
        };
        let start = if rng.chance(0.8) {
            0.0
        } else {
            *rng.pick(&[1e-6, -1.0, 1e4, 1e300, f64::NAN, f64::NEG_INFINITY, 5e-324])
        };
        let stop_defined = *rng.pick(&[0, 0, 1]);
        let stop = if rng.chance(0.7) {
            start + rng.pick(&[1e-4, 1e-3, 1.0])
        } else {
            *rng.pick(&[start, start - 1.0, f64::NAN, f64::INFINITY, 1e300])
        };
        let tol_bad =
            tol_defined != 0 && !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0);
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

    fn simple(&mut self, k: usize, i: usize, f: Func) {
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

    /// Value references for a get or set of `kind`: mostly right, some unknown, huge or of
    /// another type. Returns them and whether any is wrong.
    fn pick_vrs(&mut self, k: usize, kind: Kind, prefer_inputs: bool) -> (Vec<u32>, bool) {
        let vars = self.sides[k].vars;
        let of_kind: Vec<&Variable> = vars.iter().filter(|v| family(v.kind) == kind).collect();
        let inputs: Vec<&Variable> = of_kind
            .iter()
            .copied()
            .filter(|v| v.causality == Causality::Input)
            .collect();
        let rng = &mut self.rng;
        let n = match rng.below(20) {
            0 => 0,
            1 | 2 => of_kind.len(),
            3..=7 => 2 + rng.below(3),
            _ => 1,
        };
        let mut vrs = Vec::with_capacity(n);
        let mut wrong = false;
        for _ in 0..n {
            let r = rng.below(100);
            let vr = if r < 85 && !of_kind.is_empty() {
                if prefer_inputs && !inputs.is_empty() && rng.chance(0.85) {
                    rng.pick(&inputs).vr
                } else {
                    rng.pick(&of_kind).vr
                }
            } else if r < 90 {
                rng.pick(vars).vr
            } else if r < 95 {
                *rng.pick(&[0, 8, 9, 25, 29, 38, 39, 49, 99, 1000])
            } else {
                let random = rng.next() as u32;
                *rng.pick(&[u32::MAX, 0x8000_0000, 0x7fff_ffff, random])
            };
            match vars.iter().find(|v| v.vr == vr) {
                Some(v) if family(v.kind) == kind => {}
                _ => wrong = true,
            }
            vrs.push(vr);
        }
        (vrs, wrong)
    }

    fn get(&mut self, k: usize, i: usize, f: Func) {
        let kind = match f {
            F::GetReal => Kind::Real,
            F::GetInteger => Kind::Integer,
            F::GetBoolean => Kind::Boolean,
            _ => Kind::String,
        };
        let (vrs, wrong) = self.pick_vrs(k, kind, false);
        let null_vr = !vrs.is_empty() && self.rng.chance(0.03);
        let null_value = !vrs.is_empty() && self.rng.chance(0.03);
        self.get_with(k, i, f, &vrs, wrong, null_vr, null_value);
    }

    #[allow(clippy::too_many_arguments)]
    fn get_with(
        &mut self,
        k: usize,
        i: usize,
        f: Func,
        vrs: &[u32],
        wrong: bool,
        null_vr: bool,
        null_value: bool,
    ) -> Option<Vec<f64>> {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let n = vrs.len();
        let vr_p = if null_vr || (n == 0 && self.rng.chance(0.5)) {
            null()
        } else {
            vrs.as_ptr()
        };
        let what = format!("vr {vrs:?}{}", if null_value { ", value NULL" } else { "" });
        let mut reals = vec![f64::from_bits(0x7ff8_dead_beef_0001); n];
        let mut ints = vec![i32::MIN + 7; n];
        let mut strs: Vec<fmi2String> = vec![null(); n];
        self.before(k, f, &what);
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: the arrays have `n` elements (or are NULL, which the FMU must refuse).
        let status = unsafe {
            match f {
                F::GetReal => lib.fmi2GetReal(
                    c,
                    vr_p,
                    n,
                    if null_value {
                        null_mut()
                    } else {
                        reals.as_mut_ptr()
                    },
                ),
                F::GetInteger => lib.fmi2GetInteger(
                    c,
                    vr_p,
                    n,
                    if null_value {
                        null_mut()
                    } else {
                        ints.as_mut_ptr()
                    },
                ),
                F::GetBoolean => lib.fmi2GetBoolean(
                    c,
                    vr_p,
                    n,
                    if null_value {
                        null_mut()
                    } else {
                        ints.as_mut_ptr()
                    },
                ),
                _ => lib.fmi2GetString(
                    c,
                    vr_p,
                    n,
                    if null_value {
                        null_mut()
                    } else {
                        strs.as_mut_ptr()
                    },
                ),
            }
        };
        let elapsed = t0.elapsed();
        // Copy the texts at once: they live until the instance's next fmi2GetString.
        let texts: Vec<Option<Vec<u8>>> = strs
            .iter()
            .map(|p| {
                // SAFETY: NULL or a NUL-terminated string the FMU keeps alive until its next call.
                (!p.is_null()).then(|| unsafe { CStr::from_ptr(*p) }.to_bytes().to_vec())
            })
            .collect();
        self.after(k, f, status, elapsed, what);
        let bad_pointer = n > 0 && (null_vr || null_value);
        // The plant's outputs are valid in every state after initialization.
        let plant_after_init = k == 0
            && matches!(
                exact(states),
                Some(State::StepComplete | State::StepFailed | State::Terminated)
            );
        let must_pass = n == 0 || (plant_after_init && !wrong && !bad_pointer);
        self.expect(f, status, states, wrong || bad_pointer, must_pass);
        if status != OK && status != WARNING {
            return None;
        }
        let side = &self.sides[k];
        let mut problems = Vec::new();
        for (j, vr) in vrs.iter().enumerate() {
            let Some(v) = side.var(*vr) else { continue };
            match f {
                F::GetReal if !reals[j].is_finite() => {
                    problems.push(format!("{} = {} read with fmi2OK", v.name, reals[j]))
                }
                F::GetInteger if !integer_ok(v, ints[j]) => {
                    problems.push(format!("{} = {} read with fmi2OK", v.name, ints[j]))
                }
                F::GetBoolean if ints[j] != 0 && ints[j] != 1 => {
                    problems.push(format!("Boolean {} = {} read", v.name, ints[j]))
                }
                F::GetString => match &texts[j] {
                    None => problems.push(format!("String {} read as NULL", v.name)),
                    Some(t) if std::str::from_utf8(t).is_err() => {
                        problems.push(format!("String {} is not UTF-8", v.name))
                    }
                    Some(t) => {
                        if let Some(expected) = &side.insts[i].profile
                            && v.name == "profile"
                            && t != expected
                        {
                            problems.push(format!(
                                "profile reads {:?}, was set to {:?}",
                                String::from_utf8_lossy(t),
                                String::from_utf8_lossy(expected)
                            ));
                        }
                    }
                },
                _ => {}
            }
        }
        for p in problems {
            self.violation(format!("{}: {p} (state {})", f.name(), show_states(states)));
        }
        Some(reals)
    }

    /// Every Real, read at once, when the state allows it.
    fn read_all_reals(&mut self, k: usize, i: usize) -> Option<Vec<f64>> {
        let states = self.sides[k].insts[i].states;
        if !allowed_everywhere(F::GetReal, states) {
            return None;
        }
        let vrs: Vec<u32> = self.sides[k]
            .vars
            .iter()
            .filter(|v| v.kind == Kind::Real)
            .map(|v| v.vr)
            .collect();
        self.get_with(k, i, F::GetReal, &vrs, false, false, false)
    }

    fn set(&mut self, k: usize, i: usize, f: Func) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let kind = match f {
            F::SetReal => Kind::Real,
            F::SetInteger => Kind::Integer,
            F::SetBoolean => Kind::Boolean,
            _ => Kind::String,
        };
        let stepping = exact(states) == Some(State::StepComplete);
        let (vrs, wrong) = self.pick_vrs(k, kind, stepping);
        let n = vrs.len();
        let weird_share = if stepping { 0.05 } else { 0.12 };
        let mut reals = Vec::with_capacity(n);
        let mut ints = Vec::with_capacity(n);
        let mut texts: Vec<Option<CString>> = Vec::with_capacity(n);
        let mut raw_texts: Vec<Vec<u8>> = Vec::with_capacity(n);
        let mut bad_value = false;
        let mut not_settable = false;
        let mut odd_parameter = false;
        for vr in &vrs {
            let var = self.sides[k].var(*vr);
            let weird = self.rng.chance(weird_share);
            odd_parameter |= weird && var.is_some_and(|v| v.causality == Causality::Parameter);
            if let (Some(v), Some(s)) = (var, exact(states))
                && family(v.kind) == kind
                && !settable(v, s)
            {
                not_settable = true;
            }
            match kind {
                Kind::Real => {
                    let x = match var {
                        Some(v) if !weird => sensible_real(&mut self.rng, v),
                        _ => weird_real(&mut self.rng),
                    };
                    bad_value |= !x.is_finite();
                    reals.push(x);
                }
                Kind::Integer => ints.push(match var {
                    Some(v) if !weird => sensible_integer(&mut self.rng, v),
                    _ => weird_integer(&mut self.rng),
                }),
                Kind::Boolean => ints.push(if weird {
                    weird_integer(&mut self.rng)
                } else {
                    self.rng.below(2) as i32
                }),
                _ => {
                    let t = if var.is_some_and(|v| v.name == "profile") || weird {
                        profile_text(&mut self.rng)
                    } else {
                        b"dwell 1us".to_vec()
                    };
                    if self.rng.chance(0.03) {
                        texts.push(None);
                        bad_value = true;
                    } else {
                        bad_value |= std::str::from_utf8(&t).is_err();
                        texts.push(Some(c_bytes(&t)));
                    }
                    raw_texts.push(t.into_iter().filter(|b| *b != 0).collect());
                }
            }
        }
        let null_vr = n > 0 && self.rng.chance(0.03);
        let null_value = n > 0 && self.rng.chance(0.03);
        let vr_p = if null_vr || (n == 0 && self.rng.chance(0.5)) {
            null()
        } else {
            vrs.as_ptr()
        };
        let str_ptrs: Vec<fmi2String> = texts
            .iter()
            .map(|t| t.as_ref().map_or(null(), |s| s.as_ptr()))
            .collect();
        let what = match kind {
            Kind::Real => format!("vr {vrs:?} = {reals:?}"),
            Kind::String => format!(
                "vr {vrs:?} = {:?}",
                raw_texts
                    .iter()
                    .map(|t| String::from_utf8_lossy(&t[..t.len().min(60)]).into_owned())
                    .collect::<Vec<_>>()
            ),
            _ => format!("vr {vrs:?} = {ints:?}"),
        } + if null_vr { " (vr NULL)" } else { "" }
            + if null_value { " (value NULL)" } else { "" };
        // Before a single Real set, the old value, to check that a refused set keeps it.
        let single = n == 1 && kind == Kind::Real && !wrong && !null_vr;
        let before = if single && allowed_everywhere(F::GetReal, states) {
            self.get_with(k, i, F::GetReal, &vrs, false, false, false)
        } else {
            None
        };
        self.before(k, f, &what);
        let t0 = Instant::now();
        let lib = &self.sides[k].lib;
        // SAFETY: the arrays have `n` elements (or are NULL, which the FMU must refuse); the
        // strings are NULL or NUL-terminated.
        let status = unsafe {
            match kind {
                Kind::Real => {
                    lib.fmi2SetReal(c, vr_p, n, if null_value { null() } else { reals.as_ptr() })
                }
                Kind::Integer => {
                    lib.fmi2SetInteger(c, vr_p, n, if null_value { null() } else { ints.as_ptr() })
                }
                Kind::Boolean => {
                    lib.fmi2SetBoolean(c, vr_p, n, if null_value { null() } else { ints.as_ptr() })
                }
                _ => lib.fmi2SetString(
                    c,
                    vr_p,
                    n,
                    if null_value {
                        null()
                    } else {
                        str_ptrs.as_ptr()
                    },
                ),
            }
        };
        self.after(k, f, status, t0.elapsed(), what);
        let must_fail = wrong || bad_value || not_settable || (n > 0 && (null_vr || null_value));
        self.expect(f, status, states, must_fail, n == 0);
        // Odd parameter values may have been taken (all of them, or those before a refusal).
        if odd_parameter && (status == OK || n > 1) {
            self.sides[k].insts[i].expensive = true;
        }
        // The profile the controller holds now.
        if kind == Kind::String {
            let profile_vr = self.sides[k]
                .var(46)
                .filter(|v| v.name == "profile")
                .map(|v| v.vr);
            let inst = &mut self.sides[k].insts[i];
            if status == OK {
                if let Some(j) = vrs.iter().rposition(|vr| Some(*vr) == profile_vr) {
                    inst.profile = Some(raw_texts[j].clone());
                }
            } else if n > 1 {
                inst.profile = None;
            }
        }
        if status == ERROR {
            // A refused set keeps the old value, and the getters stay finite.
            if let Some(old) = before {
                let vr = vrs[0];
                if let Some(now) = self.get_with(k, i, F::GetReal, &[vr], false, false, false)
                    && now[0].to_bits() != old[0].to_bits()
                {
                    let name = self.sides[k].var(vr).map_or("?", |v| v.name);
                    self.violation(format!(
                        "a refused fmi2SetReal changed '{name}' from {} to {}",
                        old[0], now[0]
                    ));
                }
            }
            self.read_all_reals(k, i);
        }
    }

    // --- stepping ---------------------------------------------------------------------------

    /// Asks the FMU for its time (a recorded call); None if it may not say.
    fn ask_time(&mut self, k: usize, i: usize) -> Option<f64> {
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

    fn do_step(&mut self, k: usize, i: usize) {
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

    // --- FMU states -------------------------------------------------------------------------

    fn foreign_snapshot(&mut self, k: usize) -> Option<fmi2FMUstate> {
        let other = &self.sides[1 - k].snaps;
        (!other.is_empty()).then(|| other[self.rng.below(other.len())].ptr)
    }

    fn get_fmu_state(&mut self, k: usize, i: usize) {
        let (c, states, time) = {
            let inst = &self.sides[k].insts[i];
            (inst.c, inst.states, inst.time)
        };
        let n_own = self.sides[k].snaps.len();
        let r = self.rng.below(100);
        let (mut slot, how, own): (fmi2FMUstate, &str, Option<usize>) = if r < 30 && n_own > 0 {
            let j = self.rng.below(n_own);
            (self.sides[k].snaps[j].ptr, "update", Some(j))
        } else if r < 35 {
            match self.foreign_snapshot(k) {
                Some(p) => (p, "the other FMU's state", None),
                None => (null_mut(), "new", None),
            }
        } else {
            (null_mut(), "new", None)
        };
        if how == "new" && n_own >= MAX_SNAPSHOTS {
            return self.free_fmu_state(k, i);
        }
        let null_arg = self.rng.chance(0.03);
        let what = if null_arg { "FMUstate* NULL" } else { how }.to_string();
        let arg: *mut fmi2FMUstate = if null_arg { null_mut() } else { &mut slot };
        let original = slot;
        self.before(k, F::GetFmuState, &what);
        let t0 = Instant::now();
        // SAFETY: NULL or a writable slot holding NULL or a state handed out by an FMU.
        let status = unsafe { self.sides[k].lib.fmi2GetFMUstate(c, arg) };
        self.after(k, F::GetFmuState, status, t0.elapsed(), what);
        let foreign = how == "the other FMU's state";
        self.expect(F::GetFmuState, status, states, null_arg || foreign, true);
        if status != OK || null_arg {
            if slot != original {
                self.violation("a failed fmi2GetFMUstate changed *FMUstate".into());
            }
            return;
        }
        let shadow = Snap {
            ptr: slot,
            state: exact(states),
            time,
            expensive: self.sides[k].insts[i].expensive,
        };
        match own {
            Some(j) => {
                if slot != original {
                    self.violation("fmi2GetFMUstate moved an existing FMU state".into());
                }
                self.sides[k].snaps[j] = shadow;
            }
            None if slot.is_null() => self.violation("fmi2GetFMUstate: OK but NULL".into()),
            None => self.sides[k].snaps.push(shadow),
        }
    }

    fn set_fmu_state(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let n_own = self.sides[k].snaps.len();
        let r = self.rng.below(100);
        let (ptr, own, what) = if r < 85 && n_own > 0 {
            let j = self.rng.below(n_own);
            (self.sides[k].snaps[j].ptr, Some(j), "own")
        } else if r < 93 {
            match self.foreign_snapshot(k) {
                Some(p) => (p, None, "the other FMU's state"),
                None => (null_mut(), None, "NULL"),
            }
        } else {
            (null_mut(), None, "NULL")
        };
        self.before(k, F::SetFmuState, what);
        let t0 = Instant::now();
        // SAFETY: NULL or a live state handed out by one of the FMUs.
        let status = unsafe { self.sides[k].lib.fmi2SetFMUstate(c, ptr) };
        self.after(k, F::SetFmuState, status, t0.elapsed(), what.into());
        self.expect(F::SetFmuState, status, states, own.is_none(), true);
        if status != OK && own.is_some() && allowed_everywhere(F::SetFmuState, states) {
            // Why: the Rust decoder on the same bytes.
            let why = match self.snapshot_bytes(k, c, ptr) {
                Some(bytes) => format!("{:?}", (self.sides[k].validate)(&bytes)),
                None => "(cannot serialize it)".into(),
            };
            self.violation(format!(
                "an FMU state this FMU handed out does not restore: {why}"
            ));
        }
        if status == OK
            && let Some(j) = own
        {
            let snap = &self.sides[k].snaps[j];
            let (state, time, expensive) = (snap.state, snap.time, snap.expensive);
            let inst = &mut self.sides[k].insts[i];
            inst.states = state.map_or(SAVABLE, bit);
            inst.time = time;
            inst.profile = None;
            inst.expensive = expensive;
            // What the instance says its time is must be the time of the state.
            if let (Some(State::StepComplete | State::StepFailed | State::Terminated), Some(t)) =
                (state, time)
                && let Some(now) = self.ask_time(k, i)
                && now.to_bits() != t.to_bits()
            {
                self.violation(format!(
                    "after fmi2SetFMUstate the time is {now:e}, the state was taken at {t:e}"
                ));
            }
        }
    }

    /// The bytes of a state (calls not booked: for diagnostics).
    fn snapshot_bytes(&self, k: usize, c: fmi2Component, ptr: fmi2FMUstate) -> Option<Vec<u8>> {
        let lib = &self.sides[k].lib;
        let mut size = 0;
        // SAFETY: a live instance and state; the buffer has `size` bytes.
        unsafe {
            if lib.fmi2SerializedFMUstateSize(c, ptr, &mut size) != OK {
                return None;
            }
            let mut buffer = vec![0 as fmi2Byte; size];
            if lib.fmi2SerializeFMUstate(c, ptr, buffer.as_mut_ptr(), size) != OK {
                return None;
            }
            Some(buffer.into_iter().map(|b| b as u8).collect())
        }
    }

    fn free_fmu_state(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let n_own = self.sides[k].snaps.len();
        let r = self.rng.below(100);
        let (mut slot, own, what) = if r < 75 && n_own > 0 {
            let j = self.rng.below(n_own);
            (self.sides[k].snaps[j].ptr, Some(j), "own")
        } else if r < 85 {
            match self.foreign_snapshot(k) {
                Some(p) => (p, None, "the other FMU's state"),
                None => (null_mut(), None, "*FMUstate NULL"),
            }
        } else {
            (null_mut(), None, "*FMUstate NULL")
        };
        let null_arg = self.rng.chance(0.05);
        let arg: *mut fmi2FMUstate = if null_arg { null_mut() } else { &mut slot };
        let what = if null_arg { "FMUstate* NULL" } else { what };
        self.before(k, F::FreeFmuState, what);
        let t0 = Instant::now();
        // SAFETY: NULL or a writable slot holding NULL or a live state handed out by an FMU.
        let status = unsafe { self.sides[k].lib.fmi2FreeFMUstate(c, arg) };
        self.after(k, F::FreeFmuState, status, t0.elapsed(), what.into());
        let foreign = what == "the other FMU's state";
        self.expect(F::FreeFmuState, status, states, null_arg || foreign, true);
        if status == OK
            && !null_arg
            && let Some(j) = own
        {
            if !slot.is_null() {
                self.violation("fmi2FreeFMUstate did not set *FMUstate to NULL".into());
            }
            self.sides[k].snaps.swap_remove(j);
        }
    }

    fn serialize(&mut self, k: usize, i: usize, f: Func) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let n_own = self.sides[k].snaps.len();
        let (ptr, own) = if n_own > 0 && self.rng.chance(0.9) {
            let j = self.rng.below(n_own);
            (self.sides[k].snaps[j].ptr, true)
        } else {
            match self.foreign_snapshot(k) {
                Some(p) if self.rng.chance(0.5) => (p, false),
                _ => (null_mut(), false),
            }
        };
        // The size first.
        let null_size = f == F::SerializedFmuStateSize && self.rng.chance(0.05);
        let mut size = usize::MAX;
        let what = format!("own {own}{}", if null_size { ", size NULL" } else { "" });
        self.before(k, F::SerializedFmuStateSize, &what);
        let t0 = Instant::now();
        // SAFETY: NULL or a live state; `size` NULL or writable.
        let status = unsafe {
            self.sides[k].lib.fmi2SerializedFMUstateSize(
                c,
                ptr,
                if null_size { null_mut() } else { &mut size },
            )
        };
        self.after(k, F::SerializedFmuStateSize, status, t0.elapsed(), what);
        self.expect(
            F::SerializedFmuStateSize,
            status,
            states,
            !own || null_size,
            true,
        );
        if f == F::SerializedFmuStateSize || status != OK {
            return;
        }
        if size > 1 << 24 {
            self.violation(format!("fmi2SerializedFMUstateSize says {size} bytes"));
            return;
        }
        let r = self.rng.below(10);
        let (given, null_buffer) = match r {
            0 => (size.saturating_sub(1 + self.rng.below(size.max(1))), false),
            1 => (size + 16, true),
            2..=3 => (size + 1 + self.rng.below(64), false),
            _ => (size, false),
        };
        let mut buffer = vec![0x5a as fmi2Byte; given + 64];
        let what = format!(
            "size {given} of {size}{}",
            if null_buffer { ", NULL" } else { "" }
        );
        self.before(k, F::SerializeFmuState, &what);
        let t0 = Instant::now();
        // SAFETY: the buffer has at least `given` bytes (or is NULL, which the FMU must refuse).
        let status = unsafe {
            self.sides[k].lib.fmi2SerializeFMUstate(
                c,
                ptr,
                if null_buffer {
                    null_mut()
                } else {
                    buffer.as_mut_ptr()
                },
                given,
            )
        };
        self.after(k, F::SerializeFmuState, status, t0.elapsed(), what);
        self.expect(
            F::SerializeFmuState,
            status,
            states,
            given < size || null_buffer,
            true,
        );
        if status != OK {
            return;
        }
        let bytes: Vec<u8> = buffer[..size].iter().map(|b| *b as u8).collect();
        if buffer[size..].iter().any(|b| *b != 0x5a) {
            self.violation(format!(
                "fmi2SerializeFMUstate wrote past the {size} bytes it announced"
            ));
        }
        if let Err(e) = (self.sides[k].validate)(&bytes) {
            self.violation(format!(
                "bytes serialized by the shared library are refused by the Rust decoder: {e}"
            ));
        }
        let side = &mut self.sides[k];
        if side.blobs.len() < MAX_BLOBS {
            side.blobs.push(bytes);
        } else {
            let j = self.rng.below(MAX_BLOBS);
            self.sides[k].blobs[j] = bytes;
        }
    }

    fn deserialize(&mut self, k: usize, i: usize) {
        let (c, states) = (self.sides[k].insts[i].c, self.sides[k].insts[i].states);
        let rng = &mut self.rng;
        let own_blobs = &self.sides[k].blobs;
        let other_blobs = &self.sides[1 - k].blobs;
        let base: Vec<u8> = if own_blobs.is_empty() {
            Vec::new()
        } else {
            rng.pick(own_blobs).clone()
        };
        // (bytes, how, must fail)
        let (bytes, how, must_fail): (Vec<u8>, &str, bool) = match rng.below(12) {
            _ if base.is_empty() => {
                let n = rng.below(120);
                ((0..n).map(|_| rng.next() as u8).collect(), "random", true)
            }
            0..=2 => (base.clone(), "exact", false),
            3 => {
                let n = rng.below(base.len());
                (base[..n].to_vec(), "truncated", true)
            }
            4 | 5 => {
                let mut b = base.clone();
                let at = rng.below(b.len());
                b[at] ^= 1 << rng.below(8);
                (b, "one bit flipped", true)
            }
            6 => {
                let mut b = base.clone();
                for _ in 0..1 + rng.below(8) {
                    let at = rng.below(b.len());
                    b[at] = rng.next() as u8;
                }
                (b, "bytes changed", false)
            }
            7 | 8 => (rechecksum_mutation(rng, &base), "re-checksummed", false),
            9 => {
                let mut b = base.clone();
                b.extend((0..1 + rng.below(16)).map(|_| rng.next() as u8));
                (b, "with trailing bytes", true)
            }
            10 if !other_blobs.is_empty() => {
                (rng.pick(other_blobs).clone(), "the other FMU's bytes", true)
            }
            _ => {
                let n = rng.below(120);
                ((0..n).map(|_| rng.next() as u8).collect(), "random", true)
            }
        };
        let n_own = self.sides[k].snaps.len();
        let (mut slot, own) = if n_own > 0 && self.rng.chance(0.2) {
            let j = self.rng.below(n_own);
            (self.sides[k].snaps[j].ptr, Some(j))
        } else {
            (null_mut(), None)
        };
        if own.is_none() && n_own >= MAX_SNAPSHOTS {
            return self.free_fmu_state(k, i);
        }
        let null_bytes =
            bytes.is_empty() && self.rng.chance(0.5) || !bytes.is_empty() && self.rng.chance(0.02);
        let null_slot = self.rng.chance(0.03);
        let what = format!(
            "{how}, {} bytes{}{}",
            bytes.len(),
            if null_bytes { ", NULL" } else { "" },
            if null_slot { ", FMUstate* NULL" } else { "" }
        );
        let data: Vec<fmi2Byte> = bytes.iter().map(|b| *b as fmi2Byte).collect();
        let original = slot;
        self.before(k, F::DeSerializeFmuState, &what);
        let t0 = Instant::now();
        // SAFETY: `data` has `len` bytes (or is NULL); the slot is NULL or writable and holds
        // NULL or a live state of this FMU.
        let status = unsafe {
            self.sides[k].lib.fmi2DeSerializeFMUstate(
                c,
                if null_bytes { null() } else { data.as_ptr() },
                data.len(),
                if null_slot { null_mut() } else { &mut slot },
            )
        };
        self.after(k, F::DeSerializeFmuState, status, t0.elapsed(), what);
        let bad_pointer = null_slot || (null_bytes && !bytes.is_empty());
        self.expect(
            F::DeSerializeFmuState,
            status,
            states,
            must_fail || bad_pointer,
            how == "exact",
        );
        // The shared library and the Rust library decode alike.
        if !bad_pointer && allowed_everywhere(F::DeSerializeFmuState, states) {
            let rust = (self.sides[k].validate)(&bytes);
            if (status == OK) != rust.is_ok() {
                self.violation(format!(
                    "fmi2DeSerializeFMUstate returned {} for {how} bytes, the Rust decoder says {rust:?}",
                    STATUS_NAMES[(status as usize).min(6)]
                ));
            }
        }
        if status != OK {
            if slot != original {
                self.violation("a failed fmi2DeSerializeFMUstate changed *FMUstate".into());
            }
            return;
        }
        let (state, time) = saved_state(&bytes);
        let shadow = Snap {
            ptr: slot,
            state,
            time,
            expensive: how != "exact",
        };
        match own {
            Some(j) => {
                if slot != original {
                    self.violation("fmi2DeSerializeFMUstate moved an existing FMU state".into());
                }
                self.sides[k].snaps[j] = shadow;
            }
            None if slot.is_null() => self.violation("fmi2DeSerializeFMUstate: OK but NULL".into()),
            None => self.sides[k].snaps.push(shadow),
        }
    }

    // --- the rest ---------------------------------------------------------------------------

    fn derivatives(&mut self, k: usize, i: usize, f: Func) {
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

    fn status(&mut self, k: usize, i: usize, f: Func) {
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
    fn null_instance(&mut self, k: usize) {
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

    /// One step of the run on side `k`.
    fn turn(&mut self, k: usize) {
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

    /// Starts a round that depends on nothing but its seed (every instance and state of the
    /// previous round is freed by then).
    fn start_round(&mut self, seed: u64) {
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
    fn finish(&mut self) {
        for k in 0..2 {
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

    fn report(&self, seed: u64, rounds: u64, elapsed: Duration) -> String {
        let mut out = format!(
            "abi_fuzz: {rounds} round(s) from seed {seed}, {} calls in {:.1} s\n",
            self.sides.iter().map(|s| s.calls).sum::<u64>(),
            elapsed.as_secs_f64()
        );
        for side in &self.sides {
            out += &format!(
                "\n{}: {} calls, {} successful steps; status histogram:\n{:<34}{:>9}{:>9}{:>9}{:>9}{:>7}{:>8}\n",
                side.label,
                side.calls,
                side.steps_ok,
                "function",
                "OK",
                "Warning",
                "Discard",
                "Error",
                "Fatal",
                "other"
            );
            let mut totals = [0u64; 7];
            for (f, row) in FUNCS.iter().zip(&side.histogram) {
                for (t, x) in totals.iter_mut().zip(row) {
                    *t += x;
                }
                if row.iter().sum::<u64>() > 0 {
                    out += &format!(
                        "{:<34}{:>9}{:>9}{:>9}{:>9}{:>7}{:>8}\n",
                        f.name(),
                        row[0],
                        row[1],
                        row[2],
                        row[3],
                        row[4],
                        row[5] + row[6]
                    );
                }
            }
            out += &format!(
                "{:<34}{:>9}{:>9}{:>9}{:>9}{:>7}{:>8}\n",
                "all",
                totals[0],
                totals[1],
                totals[2],
                totals[3],
                totals[4],
                totals[5] + totals[6]
            );
            for (f, n) in FUNCS.iter().zip(&side.slow_calls) {
                if *n > 0 {
                    out += &format!("{n} calls of {} took more than 10 ms\n", f.name());
                }
            }
            out += "slowest calls:\n";
            for (d, line) in &side.slowest {
                out += &format!("  {:>9.3} ms  {line}\n", d.as_secs_f64() * 1e3);
            }
        }
        let m: Vec<u64> = MESSAGES.iter().map(|m| m.load(Ordering::Relaxed)).collect();
        out += &format!(
            "\nlog messages through the C logger: {} error, {} warning, {} info, {} trace\n",
            m[1], m[2], m[3], m[5]
        );
        out
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v} is not a number")),
        Err(_) => default,
    }
}

/// Aborts the process, with the call it is stuck in, when no call finishes for `limit`.
fn watchdog(limit: Duration) {
    std::thread::spawn(move || {
        let mut last = (u64::MAX, Instant::now());
        while !DONE.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(200));
            let n = PROGRESS.load(Ordering::Relaxed);
            if n != last.0 {
                last = (n, Instant::now());
            } else if last.1.elapsed() > limit {
                let current = CURRENT.load(Ordering::Relaxed) as usize;
                let seed = SEED.load(Ordering::Relaxed);
                let side = ["plant", "controller"][current / FUNCS.len()];
                eprintln!(
                    "abi_fuzz: HANG: call #{n} ({side} {}) has not returned for {} s; reproduce with ABI_FUZZ_SEED={seed} ABI_FUZZ_ROUNDS=1 ABI_FUZZ_TRACE=1",
                    FUNCS[current % FUNCS.len()].name(),
                    limit.as_secs()
                );
                std::process::abort();
            }
        }
    });
}

#[test]
fn random_call_sequences_through_the_c_abi() {
    let seed = env_u64("ABI_FUZZ_SEED", 0x5eed_f00d_2010_1924);
    let per_fmu = env_u64("ABI_FUZZ_CALLS", 100_000);
    let rounds = env_u64("ABI_FUZZ_ROUNDS", 3);
    let trace_all = std::env::var_os("ABI_FUZZ_TRACE").is_some_and(|v| v != "0");
    ECHO_LOG.store(
        std::env::var_os("ABI_FUZZ_LOG").is_some_and(|v| v != "0"),
        Ordering::Relaxed,
    );
    log::set_logger(&COUNTING_LOG).expect("the only logger of this test binary");
    log::set_max_level(log::LevelFilter::Trace);
    watchdog(Duration::from_secs(30));

    let functions = Box::new(fmi2CallbackFunctions {
        logger: Some(fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    });
    let mut fuzz = Fuzzer {
        rng: Rng::new(seed),
        seed,
        sides: [
            Side::new::<Plant>("plant", "compliant_mechanism"),
            Side::new::<Controller>("controller", "feedback_linearizing_controller"),
        ],
        functions,
        trace: VecDeque::new(),
        trace_all,
        violations: Vec::new(),
        total_calls: 0,
        current: None,
    };
    let start = Instant::now();
    for round in 0..rounds {
        fuzz.start_round(seed.wrapping_add(round));
        let target = fuzz.sides.each_ref().map(|s| s.calls + per_fmu);
        while (0..2).any(|k| fuzz.sides[k].calls < target[k]) {
            let k = if fuzz.sides[0].calls >= target[0] {
                1
            } else if fuzz.sides[1].calls >= target[1] {
                0
            } else {
                fuzz.rng.below(2)
            };
            fuzz.turn(k);
        }
        fuzz.finish();
    }
    let elapsed = start.elapsed();
    DONE.store(true, Ordering::Relaxed);
    let report = fuzz.report(seed, rounds, elapsed);
    println!("{report}");

    let mut failures: Vec<String> = fuzz
        .violations
        .iter()
        .map(|v| match v.repeats {
            0 => v.text.clone(),
            n => format!("{}\n    ({n} more like it)", v.text),
        })
        .collect();
    if MESSAGES
        .iter()
        .map(|m| m.load(Ordering::Relaxed))
        .sum::<u64>()
        == 0
    {
        failures.push("the C logger never received a message".into());
    }
    for side in &fuzz.sides {
        if side.steps_ok < rounds * per_fmu / 20 {
            failures.push(format!(
                "{}: only {} successful steps: the sequences do not reach stepping often enough",
                side.label, side.steps_ok
            ));
        }
    }
    let bound = Duration::from_secs(120) * (rounds * per_fmu.div_ceil(100_000)) as u32;
    if elapsed > bound {
        failures.push(format!(
            "the run took {:.1} s (bound {} s)",
            elapsed.as_secs_f64(),
            bound.as_secs()
        ));
    }
    assert!(
        failures.is_empty(),
        "{} problem(s) (reproduce one with ABI_FUZZ_SEED=<its seed> ABI_FUZZ_ROUNDS=1):\n{}\n\n{report}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// What the fuzzer found, as scripted call sequences.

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
