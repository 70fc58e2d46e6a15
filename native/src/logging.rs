//! The FMUs' log lines. The `fmi` crate's logger callback turns every `fmi2CallbackLogger` call
//! into a `log` record whose target is the instance name (fmi2Warning → Warn, fmi2Discard →
//! Trace, fmi2Error and fmi2Fatal → Error, fmi2OK → Info). This logger keeps the lines that
//! report a failure (Discard, Error, Fatal), for the message of a run that ends early, and echoes
//! every line to stderr when asked.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// One line an FMU sent.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    pub instance: String,
    pub level: log::Level,
    pub message: String,
}

impl Line {
    fn label(&self) -> &'static str {
        match self.level {
            log::Level::Error => "Error",
            log::Level::Warn => "Warning",
            log::Level::Trace => "Discard",
            _ => "OK",
        }
    }
}

impl std::fmt::Display for Line {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}] {}: {}", self.instance, self.label(), self.message)
    }
}

struct FmuLogger {
    echo: AtomicBool,
    failures: Mutex<Vec<Line>>,
}

static LOGGER: FmuLogger = FmuLogger {
    echo: AtomicBool::new(false),
    failures: Mutex::new(Vec::new()),
};

impl log::Log for FmuLogger {
    fn enabled(&self, _metadata: &log::Metadata) -> bool {
        true
    }

    fn log(&self, record: &log::Record) {
        // Only the FMUs' callback lines (the fmi crate's own debug output is not wanted here).
        if record.module_path() != Some("logger") {
            return;
        }
        let line = Line {
            instance: record.target().to_string(),
            level: record.level(),
            message: record.args().to_string(),
        };
        if self.echo.load(Ordering::Relaxed) {
            eprintln!("{line}");
        }
        if matches!(line.level, log::Level::Error | log::Level::Trace)
            && let Ok(mut v) = self.failures.lock()
        {
            v.push(line);
        }
    }

    fn flush(&self) {}
}

/// Installs the logger (once per process; later calls only change `echo`).
pub fn install(echo: bool) {
    LOGGER.echo.store(echo, Ordering::Relaxed);
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(log::LevelFilter::Trace);
    }
}

/// Takes the failure lines logged since the last call.
pub fn take_failures() -> Vec<Line> {
    LOGGER
        .failures
        .lock()
        .map(|mut v| std::mem::take(&mut *v))
        .unwrap_or_default()
}
