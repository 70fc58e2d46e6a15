//! Log lines through the master's `fmi2CallbackLogger`, filtered by the declared LogCategories
//! that `fmi2SetDebugLogging` switches on and off.

use fmi::fmi2::binding::{fmi2CallbackFunctions, fmi2CallbackLogger, fmi2ComponentEnvironment};
use std::ffi::CString;

/// Log status, as `fmi2Status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

impl Level {
    fn status(self) -> fmi::fmi2::binding::fmi2Status {
        use fmi::fmi2::binding::*;
        match self {
            Level::Ok => fmi2Status_fmi2OK,
            Level::Warning => fmi2Status_fmi2Warning,
            Level::Discard => fmi2Status_fmi2Discard,
            Level::Error => fmi2Status_fmi2Error,
            Level::Fatal => fmi2Status_fmi2Fatal,
        }
    }

    /// The category a message of this level is filed under.
    pub fn category(self) -> &'static str {
        match self {
            Level::Ok => "logCalls",
            Level::Warning => "logStatusWarning",
            Level::Discard => "logStatusDiscard",
            Level::Error | Level::Fatal => "logStatusError",
        }
    }
}

/// The master's logger plus which categories are on.
pub struct Logger {
    callback: fmi2CallbackLogger,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    categories: &'static [&'static str],
    enabled: Vec<bool>,
    /// Whether a message of each [`Level`] reaches the master (kept in step with `enabled`, so
    /// the check on every call is one load).
    level_on: [bool; 5],
}

// SAFETY: the logger callback and its environment pointer belong to the master, which by the FMI
// standard may call an instance from any thread as long as calls to one instance are not
// concurrent; the logger only forwards them.
unsafe impl Send for Logger {}

impl Logger {
    /// A logger for one instance. `functions` may be NULL (then nothing is logged).
    ///
    /// # Safety
    /// `functions` must be NULL or point to a valid `fmi2CallbackFunctions`.
    pub unsafe fn new(
        functions: *const fmi2CallbackFunctions,
        instance_name: &str,
        categories: &'static [&'static str],
        logging_on: bool,
    ) -> Logger {
        // SAFETY: the caller guarantees `functions` is NULL or valid; we copy what we need.
        let (callback, environment) = match unsafe { functions.as_ref() } {
            Some(f) => (f.logger, f.componentEnvironment),
            None => (None, std::ptr::null_mut()),
        };
        let mut logger = Logger {
            callback,
            environment,
            instance_name: c_string(instance_name),
            categories,
            enabled: vec![logging_on; categories.len()],
            level_on: [false; 5],
        };
        logger.refresh();
        // A status other than OK comes with its message (FMI 2.0 §2.1.3), so warnings, discards
        // and errors are reported even when debug logging is off, unless switched off by name.
        for category in ["logStatusError", "logStatusDiscard", "logStatusWarning"] {
            logger.set_category(category, true);
        }
        logger
    }

    /// The instance name as given to `fmi2Instantiate`.
    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// Switches one declared category; returns false if the category is not declared.
    pub fn set_category(&mut self, name: &str, on: bool) -> bool {
        let found = match self.categories.iter().position(|c| *c == name) {
            Some(i) => {
                self.enabled[i] = on;
                true
            }
            None => false,
        };
        self.refresh();
        found
    }

    /// Switches every category.
    pub fn set_all(&mut self, on: bool) {
        self.enabled.iter_mut().for_each(|e| *e = on);
        self.refresh();
    }

    fn refresh(&mut self) {
        let levels = [
            Level::Ok,
            Level::Warning,
            Level::Discard,
            Level::Error,
            Level::Fatal,
        ];
        for level in levels {
            let category = level.category();
            self.level_on[level as usize] = self.callback.is_some()
                && self
                    .categories
                    .iter()
                    .position(|c| *c == category)
                    .is_some_and(|i| self.enabled[i]);
        }
    }

    /// Whether messages of `level` would reach the master.
    #[inline]
    pub fn wants(&self, level: Level) -> bool {
        self.level_on[level as usize]
    }

    /// Sends `message` with `level` if its category is on.
    pub fn log(&self, level: Level, message: &str) {
        if !self.wants(level) {
            return;
        }
        let Some(callback) = self.callback else {
            return;
        };
        let category = c_string(level.category());
        let text = c_string(message);
        // SAFETY: the callback is the master's logger; every pointer is a valid NUL-terminated
        // string that outlives the call, and the format "%s" consumes exactly one argument.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                level.status(),
                category.as_ptr(),
                c"%s".as_ptr(),
                text.as_ptr(),
            );
        }
    }
}

/// A C string from any text (interior NULs are replaced, never a failure).
fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', "\\0")).unwrap_or_default()
}
