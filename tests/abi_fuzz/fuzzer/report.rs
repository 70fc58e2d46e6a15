//! The report printed after a run: calls and successful steps per FMU, the histogram of statuses
//! by function, the slow and the slowest calls, and the log messages that reached the C logger.

use super::Fuzzer;
use crate::counting_log::MESSAGES;
use crate::rules::FUNCS;
use std::sync::atomic::Ordering;
use std::time::Duration;

impl Fuzzer {
    pub fn report(&self, seed: u64, rounds: u64, elapsed: Duration) -> String {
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
