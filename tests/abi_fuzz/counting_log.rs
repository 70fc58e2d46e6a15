//! Logging: the C logger of fmi-sys formats the variadic call and hands the text to the `log`
//! crate; this counts what arrives (and, with `ABI_FUZZ_LOG=1`, prints it).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

pub static MESSAGES: [AtomicU64; 6] = [const { AtomicU64::new(0) }; 6];

pub struct CountingLog;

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

pub static COUNTING_LOG: CountingLog = CountingLog;
/// `ABI_FUZZ_LOG=1`: also print every message.
pub static ECHO_LOG: AtomicBool = AtomicBool::new(false);
