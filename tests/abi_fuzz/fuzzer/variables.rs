//! Getting and setting variables: value references mostly right, some unknown, huge or of another
//! type; NULL arrays; sensible and weird values. A read with fmi2OK must be finite and in range,
//! a refused set must keep the previous value, and the profile must read back as set.

use super::Fuzzer;
use crate::rules::{
    ERROR, Func, Func as F, OK, WARNING, allowed_everywhere, exact, family, settable, show_states,
};
use crate::values::{
    c_bytes, integer_ok, profile_text, sensible_integer, sensible_real, weird_integer, weird_real,
};
use fmi2_slave::fmi::fmi2::binding::fmi2String;
use fmi2_slave::state::State;
use fmi2_slave::{Causality, Kind, Variable};
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::time::Instant;

impl Fuzzer {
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

    pub(super) fn get(&mut self, k: usize, i: usize, f: Func) {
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
        // The state derivatives (locals) are refused where they overflow (a force near 1e300 N).
        let derivative = vrs.iter().any(|&vr| {
            self.sides[k]
                .var(vr)
                .is_some_and(|v| v.causality == Causality::Local)
        });
        let must_pass = n == 0 || (plant_after_init && !wrong && !bad_pointer && !derivative);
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

    pub(super) fn set(&mut self, k: usize, i: usize, f: Func) {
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
}
