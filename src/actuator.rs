//! A moving-coil (Lorentz) actuator: a coil of resistance R and inductance L in a permanent
//! magnet's field, whose force on the shuttle is F = K_f·i and whose motion induces the back-EMF
//! K_f·v (the same constant, by energy conservation: the mechanical power F·v is the electrical
//! power K_f·v·i taken from the coil). The electrical equation is
//!
//! ```text
//!     V = R i + L di/dt + K_f v,        |V| <= V_max,
//! ```
//!
//! driven either by a voltage command (V = clamp(V_cmd)) or by a current amplifier with its own
//! loop of bandwidth ω_a, which applies V = R i + K_f v + L ω_a (i_cmd − i) within the same supply
//! limits, so that di/dt = ω_a (i_cmd − i) while it is not saturated.
//!
//! With the commands and the velocity held over a step, di/dt is a continuous, piecewise affine
//! function of i alone (one piece per regime: below −V_max, within the limits, above +V_max).
//! Each piece is solved exactly, i(t) = i_∞ + (i − i_∞) e^{−βt}; a one-dimensional autonomous
//! solution is monotone, so the applied voltage (affine in i) crosses each limit at most once
//! and a step has at most three pieces, whose switching times are solved in closed form. The
//! step is therefore exact to rounding: no integrator error to control.

use crate::physics::PhysicsError;

/// The coil and its supply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coil {
    /// Resistance [Ω].
    pub r: f64,
    /// Inductance [H].
    pub l: f64,
    /// Force constant = back-EMF constant [N/A = V·s/m].
    pub k_f: f64,
    /// Supply limit [V]: the applied voltage stays within ±v_max.
    pub v_max: f64,
}

/// When a command set at a communication point starts to drive the coil: the actuator's
/// `command_delay` (Enumeration `CommandDelay`), and the controller's model of it.
///
/// With `OneStep` the command of a point drives the step after the one that starts there, as
/// the register of a double-buffered DAC loaded at every sample does (a digital controller's
/// one-sample computation delay). The force's derivatives at a point are then those of a command
/// set one point earlier: known before the master sets anything there, so a master that follows
/// FMI 2.0's order (outputs read, then inputs set) passes the plant the force the coil will
/// really apply (docs/physics.md §8.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum CommandDelay {
    /// The command drives the step that starts where it is set.
    #[default]
    Immediate = 1,
    /// It drives the step after that one; the first step is driven by the first command.
    OneStep = 2,
}

/// What drives the coil, held over a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// The voltage command [V], clamped to the supply.
    Voltage { v_cmd: f64 },
    /// A current amplifier asked for the force `f_cmd` [N] (the current f_cmd / K_f), with a
    /// current loop of bandwidth `omega` [rad/s].
    CurrentAmplifier { f_cmd: f64, omega: f64 },
}

/// The applied voltage before the limits, u(i) = a + b i, for a drive at shuttle velocity v.
#[derive(Debug, Clone, Copy)]
struct Affine {
    a: f64,
    b: f64,
}

/// One regime of the step: di/dt = α − β i.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Regime {
    Low,
    Within,
    High,
}

impl Coil {
    /// A coil whose every constant is finite and > 0, or the first that is not, by its
    /// parameter name.
    pub fn new(r: f64, l: f64, k_f: f64, v_max: f64) -> Result<Coil, PhysicsError> {
        for (what, value) in [("R_coil", r), ("L_coil", l), ("K_f", k_f), ("V_max", v_max)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PhysicsError::Invalid { what, value });
            }
        }
        Ok(Coil { r, l, k_f, v_max })
    }

    /// The electrical time constant L/R [s].
    pub fn tau(&self) -> f64 {
        self.l / self.r
    }

    fn affine(&self, drive: Drive, v: f64) -> Affine {
        match drive {
            Drive::Voltage { v_cmd } => Affine { a: v_cmd, b: 0.0 },
            Drive::CurrentAmplifier { f_cmd, omega } => Affine {
                a: self.k_f * v + self.l * omega * (f_cmd / self.k_f),
                b: self.r - self.l * omega,
            },
        }
    }

    fn regime(&self, u: f64) -> Regime {
        if u > self.v_max {
            Regime::High
        } else if u < -self.v_max {
            Regime::Low
        } else {
            Regime::Within
        }
    }

    /// The voltage [V] applied at current i [A] and velocity v [m/s].
    pub fn voltage(&self, drive: Drive, i: f64, v: f64) -> f64 {
        let u = self.affine(drive, v);
        (u.a + u.b * i).clamp(-self.v_max, self.v_max)
    }

    /// di/dt [A/s] at current i and velocity v.
    pub fn slope(&self, drive: Drive, i: f64, v: f64) -> f64 {
        (self.voltage(drive, i, v) - self.r * i - self.k_f * v) / self.l
    }

    /// (di/dt [A/s], d²i/dt² [A/s²]) at current i and velocity v with the drive and v held: the
    /// right-hand derivatives, in the regime the current moves into where it is on a limit.
    pub fn current_derivatives(&self, drive: Drive, i: f64, v: f64) -> (f64, f64) {
        let u = self.affine(drive, v);
        let di = self.slope(drive, i, v);
        let mut regime = self.regime(u.a + u.b * i);
        let on_limit = (u.a + u.b * i).abs() == self.v_max;
        if regime == Regime::Within && on_limit && u.b * di * (u.a + u.b * i) > 0.0 {
            // on a limit and moving beyond it
            regime = if u.a + u.b * i > 0.0 {
                Regime::High
            } else {
                Regime::Low
            };
        }
        let (_, beta) = self.line(regime, u, v);
        (di, -beta * di)
    }

    /// The applied voltage's rate of change per unit di/dt at (i, v): b within the limits, 0 on
    /// them (the drive and v held).
    pub fn voltage_slope(&self, drive: Drive, i: f64, v: f64) -> f64 {
        let u = self.affine(drive, v);
        match self.regime(u.a + u.b * i) {
            Regime::Within => u.b,
            _ => 0.0,
        }
    }

    /// (α, β) of di/dt = α − β i in `regime`.
    fn line(&self, regime: Regime, u: Affine, v: f64) -> (f64, f64) {
        let emf = self.k_f * v;
        match regime {
            Regime::High => ((self.v_max - emf) / self.l, self.r / self.l),
            Regime::Low => ((-self.v_max - emf) / self.l, self.r / self.l),
            Regime::Within => ((u.a - emf) / self.l, (self.r - u.b) / self.l),
        }
    }

    /// The current after `h` [s] from `i` [A], with the drive and the velocity v held: exact
    /// (see the module's documentation). Err names what made it non-finite.
    pub fn advance(&self, drive: Drive, i: f64, v: f64, h: f64) -> Result<f64, PhysicsError> {
        let u = self.affine(drive, v);
        if !(self.k_f * v).is_finite() {
            return Err(PhysicsError::Invalid {
                what: "v",
                value: v,
            });
        }
        if !(u.a.is_finite() && u.b.is_finite()) {
            return Err(match drive {
                Drive::CurrentAmplifier { f_cmd, .. } => PhysicsError::Invalid {
                    what: "F_cmd",
                    value: f_cmd,
                },
                Drive::Voltage { v_cmd } => PhysicsError::Invalid {
                    what: "V_cmd",
                    value: v_cmd,
                },
            });
        }
        let (mut i, mut left) = (i, h);
        let mut regime = self.regime(u.a + u.b * i);
        // at most three pieces (each limit is crossed at most once); the bound guards rounding
        for _ in 0..4 {
            let (alpha, beta) = self.line(regime, u, v);
            let i_inf = alpha / beta;
            // where this regime ends: the current at which u reaches the limit it moves towards
            // (reached only if that current lies between i and i_inf)
            let boundary = match regime {
                _ if u.b == 0.0 => None, // u is constant: no switch
                Regime::Within => {
                    let towards_high = (u.b > 0.0) == (i_inf > i);
                    if towards_high {
                        Some(((self.v_max - u.a) / u.b, Regime::High))
                    } else {
                        Some(((-self.v_max - u.a) / u.b, Regime::Low))
                    }
                }
                // saturated: back within the limits if u moves towards them
                Regime::High => Some(((self.v_max - u.a) / u.b, Regime::Within)),
                Regime::Low => Some(((-self.v_max - u.a) / u.b, Regime::Within)),
            };
            let crossing = boundary.and_then(|(i_sw, next)| {
                // reached if i_sw lies strictly between i and i_inf
                let between = (i_sw - i) * (i_inf - i_sw) > 0.0;
                let t = ((i - i_inf) / (i_sw - i_inf)).ln() / beta;
                (between && t.is_finite() && t < left).then_some((t, i_sw, next))
            });
            match crossing {
                Some((t, i_sw, next)) => {
                    i = i_sw;
                    left -= t.max(0.0);
                    regime = next;
                }
                None => {
                    let i_end = i + (i_inf - i) * -(-beta * left).exp_m1();
                    if !i_end.is_finite() {
                        return Err(PhysicsError::Invalid {
                            what: "i",
                            value: i_end,
                        });
                    }
                    return Ok(i_end);
                }
            }
        }
        // rounding put the current back on a limit it had crossed: finish in the regime there
        let (alpha, beta) = self.line(self.regime(u.a + u.b * i), u, v);
        let i_inf = alpha / beta;
        Ok(i + (i_inf - i) * -(-beta * left).exp_m1())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coil() -> Coil {
        Coil::new(10.0, 10e-6, 0.01, 5.0).unwrap()
    }

    /// Many tiny explicit midpoint steps of the same ODE: an independent check of the exact
    /// pieces and their switches.
    fn brute(c: &Coil, d: Drive, mut i: f64, v: f64, h: f64) -> f64 {
        let n = 200_000;
        let dt = h / n as f64;
        for _ in 0..n {
            let mid = i + 0.5 * dt * c.slope(d, i, v);
            i += dt * c.slope(d, mid, v);
        }
        i
    }

    #[test]
    fn voltage_step_is_the_first_order_response() {
        let c = coil();
        let d = Drive::Voltage { v_cmd: 1.0 };
        let i = c.advance(d, 0.0, 0.0, 2e-6).unwrap();
        let exact = 0.1 * (1.0 - (-2.0f64).exp());
        assert!((i - exact).abs() < 1e-15, "{i} vs {exact}");
        // beyond the supply: clamped
        let d = Drive::Voltage { v_cmd: 50.0 };
        let i = c.advance(d, 0.0, 0.0, 1e-3).unwrap();
        assert!((i - 0.5).abs() < 1e-12, "{i}");
    }

    #[test]
    fn amplifier_pieces_match_a_fine_integration() {
        let c = coil();
        let omega = std::f64::consts::TAU * 1e6;
        for (f_cmd, i0, v) in [
            (1e-3, 0.0, 0.0),
            (1e-3, 0.0, 5.0),
            (-1e-3, 0.08, -20.0),
            (5e-3, -0.2, 3.0),
            (0.0, 0.3, 0.0),
        ] {
            let d = Drive::CurrentAmplifier { f_cmd, omega };
            for h in [2e-8, 3e-7, 4e-6] {
                let exact = c.advance(d, i0, v, h).unwrap();
                let fine = brute(&c, d, i0, v, h);
                assert!(
                    (exact - fine).abs() < 1e-9 * (exact.abs() + 1e-3),
                    "F_cmd {f_cmd}, i0 {i0}, v {v}, h {h}: {exact} vs {fine}"
                );
            }
        }
    }

    #[test]
    fn current_derivatives_match_differences_of_the_exact_step() {
        let c = coil();
        let omega = std::f64::consts::TAU * 1e6;
        for (d, i0, v) in [
            (Drive::Voltage { v_cmd: 3.0 }, 0.05, 4.0),
            (Drive::CurrentAmplifier { f_cmd: 5e-4, omega }, 0.01, -3.0),
            (Drive::CurrentAmplifier { f_cmd: 5e-3, omega }, 0.0, 0.0), // saturated
        ] {
            let (di, d2i) = c.current_derivatives(d, i0, v);
            let dt = 1e-10;
            let at = |t: f64| c.advance(d, i0, v, t).unwrap();
            let (i1, i2) = (at(dt), at(2.0 * dt));
            let fd1 = (-3.0 * i0 + 4.0 * i1 - i2) / (2.0 * dt);
            let fd2 = (i0 - 2.0 * i1 + i2) / (dt * dt);
            assert!((di - fd1).abs() < 1e-6 * di.abs(), "{d:?}: {di} vs {fd1}");
            assert!(
                (d2i - fd2).abs() < 1e-3 * d2i.abs(),
                "{d:?}: {d2i} vs {fd2}"
            );
        }
    }

    #[test]
    fn bad_constants_are_named() {
        let e = Coil::new(0.0, 1e-5, 0.01, 5.0).unwrap_err().to_string();
        assert!(e.starts_with("R_coil = "), "{e}");
        let e = Coil::new(10.0, f64::NAN, 0.01, 5.0)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("L_coil = "), "{e}");
        let e = Coil::new(10.0, 1e-5, 0.01, -1.0).unwrap_err().to_string();
        assert!(e.starts_with("V_max = "), "{e}");
    }
}
