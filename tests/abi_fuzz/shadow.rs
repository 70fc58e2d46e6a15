//! The shadow the fuzzer keeps of each FMU under test: its live instances (the states each may
//! be in, its time, the controller's profile), the FMU states it handed out and what they hold,
//! the serialized bytes seen, and the counts the report is made of.

use crate::common::load;
use crate::rules::FUNCS;
use fmi2_slave::fmi::fmi2::binding::{
    Fmi2Binding, fmi2Component, fmi2FMUstate, fmi2ValueReference,
};
use fmi2_slave::instance::Instance;
use fmi2_slave::state::State;
use fmi2_slave::{Model, ModelError, Variable};
use std::ffi::CString;
use std::time::Duration;

/// What the harness knows about one live instance.
pub struct Inst {
    pub c: fmi2Component,
    pub id: usize,
    /// The life-cycle states it may be in (a bit set over `STATES`).
    pub states: u8,
    /// Its time, when known.
    pub time: Option<f64>,
    /// The controller's profile text, when known.
    pub profile: Option<Vec<u8>>,
    /// Set up with a tolerance so tight, or with parameter values so odd, that a step may
    /// exhaust the integrator's budget: stepped rarely, so the run stays short.
    pub expensive: bool,
}

/// An FMU state handed out by the FMU, with what it holds (when known).
pub struct Snap {
    pub ptr: fmi2FMUstate,
    pub state: Option<State>,
    pub time: Option<f64>,
    pub expensive: bool,
}

/// One FMU under test and everything the harness keeps about it.
pub struct Side {
    pub label: &'static str,
    pub lib: Fmi2Binding,
    pub guid: CString,
    pub vars: &'static [Variable],
    pub categories: &'static [&'static str],
    /// Whether its model description offers Model Exchange too.
    pub model_exchange: bool,
    pub validate: fn(&[u8]) -> Result<(), ModelError>,
    pub insts: Vec<Inst>,
    pub snaps: Vec<Snap>,
    pub blobs: Vec<Vec<u8>>,
    pub next_id: usize,
    pub calls: u64,
    pub histogram: Vec<[u64; 7]>,
    pub slowest: Vec<(Duration, String)>,
    /// Calls that took more than 10 ms, by function.
    pub slow_calls: Vec<u64>,
    pub huge_steps: u32,
    pub steps_ok: u64,
}

impl Side {
    pub fn new<M: Model>(label: &'static str, crate_name: &str) -> Side {
        Side {
            label,
            lib: load(crate_name),
            guid: CString::new(M::GUID).expect("GUID"),
            vars: M::VARIABLES,
            categories: M::LOG_CATEGORIES,
            model_exchange: M::MODEL_EXCHANGE,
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

    pub fn var(&self, vr: fmi2ValueReference) -> Option<&'static Variable> {
        self.vars.iter().find(|v| v.vr == vr)
    }
}
