//! The signals of one closed-loop run, sampled at the communication points t_0 .. t_n (SI
//! units), with the CSV the Python master writes (same columns and header) and its summary
//! figures.

use crate::master::{CONTROLLER_OUTPUTS, PLANT_OUTPUTS};
use std::io::Write;

/// Recorded signals per sample (time is not stored: t_k = t0 + k h).
pub const COLUMNS: usize = PLANT_OUTPUTS.len() + CONTROLLER_OUTPUTS.len();

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    /// Completed, with at least one step that returned fmi2Warning.
    Warning,
    /// Ended by a call that returned `Discard`, `Error` or `Fatal`.
    Failed(&'static str),
}

impl Status {
    pub fn label(self) -> &'static str {
        match self {
            Status::Ok => "OK",
            Status::Warning => "Warning",
            Status::Failed(s) => s,
        }
    }
}

/// One run.
#[derive(Debug, Clone)]
pub struct Record {
    pub name: String,
    pub start_time: f64,
    pub step_size: f64,
    /// Completed communication steps.
    pub steps: usize,
    pub steps_planned: usize,
    pub status: Status,
    /// Time the FMUs reached [s] (the plant's last successful time after a failed step).
    pub t_end: f64,
    pub message: String,
    /// Steps that returned fmi2Warning.
    pub warnings: usize,
    /// Samples: the plant's outputs, then the controller's ([`PLANT_OUTPUTS`],
    /// [`CONTROLLER_OUTPUTS`]).
    pub rows: Vec<[f64; COLUMNS]>,
    /// Unit of time and of each signal, for the CSV header.
    pub units: Vec<String>,
    /// The plant's sigma_ult [Pa], when it has one.
    pub sigma_ult: Option<f64>,
    /// Whole run: unpacking (when done here), instantiation, initialization, loop, freeing [s].
    pub wall_time: f64,
    /// Instantiation to the end of initialization [s].
    pub init_time: f64,
    /// The stepping loop, through the last exchange and fmi2Terminate [s].
    pub loop_time: f64,
}

/// `x` as C's `%.{precision}g` (and Python's `:.{precision}g`): the shorter of fixed and
/// exponent notation, trailing zeros removed, a two-digit exponent at least.
pub fn format_g(x: f64, precision: usize) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let p = precision.max(1);
    let exp_form = format!("{:.*e}", p - 1, x);
    let (mantissa, exp) = exp_form.split_once('e').expect("exponent form");
    let exp: i32 = exp.parse().expect("exponent");
    let trim = |s: &str| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if exp < -4 || exp >= p as i32 {
        let sign = if exp < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim(mantissa), exp.abs())
    } else {
        let decimals = (p as i32 - 1 - exp).max(0) as usize;
        trim(&format!("{x:.decimals$}"))
    }
}

/// Python-style `:.{precision}f` (NaN as `nan`).
fn format_f(x: f64, precision: usize) -> String {
    if x.is_nan() {
        "nan".into()
    } else {
        format!("{x:.precision$}")
    }
}

fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(f64::NEG_INFINITY, |m, v| m.max(v.abs()))
}

/// Column index of a signal in a row.
fn plant_col(name: &str) -> usize {
    PLANT_OUTPUTS
        .iter()
        .position(|n| *n == name)
        .expect("plant output")
}
fn controller_col(name: &str) -> usize {
    PLANT_OUTPUTS.len()
        + CONTROLLER_OUTPUTS
            .iter()
            .position(|n| *n == name)
            .expect("controller output")
}

/// Summary figures of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figures {
    /// max |x| [m].
    pub peak_x: f64,
    /// max |u_beam| [1].
    pub peak_u_beam: f64,
    /// max |e_theta| [rad] over the samples whose crank reference is ≥ 15° from both dead
    /// centres (NaN if there is none).
    pub max_e_theta: f64,
    /// max |sigma| [Pa].
    pub peak_sigma: f64,
    /// max |F| [N].
    pub peak_f: f64,
}

impl Record {
    pub fn new(
        name: String,
        start_time: f64,
        step_size: f64,
        steps_planned: usize,
        units: Vec<String>,
    ) -> Self {
        Record {
            name,
            start_time,
            step_size,
            steps: 0,
            steps_planned,
            status: Status::Ok,
            t_end: start_time,
            message: String::new(),
            warnings: 0,
            rows: Vec::with_capacity(steps_planned + 1),
            units,
            sigma_ult: None,
            wall_time: 0.0,
            init_time: 0.0,
            loop_time: 0.0,
        }
    }

    #[inline]
    pub fn push(&mut self, row: [f64; COLUMNS]) {
        self.rows.push(row);
    }

    pub fn ok(&self) -> bool {
        matches!(self.status, Status::Ok | Status::Warning)
    }

    /// Time of sample k [s].
    pub fn time(&self, k: usize) -> f64 {
        self.start_time + k as f64 * self.step_size
    }

    /// Column names as the Python master writes them: `time`, `plant.<name>`,
    /// `controller.<name>`.
    pub fn column_names() -> Vec<String> {
        let mut names = vec!["time".to_string()];
        names.extend(PLANT_OUTPUTS.iter().map(|n| format!("plant.{n}")));
        names.extend(CONTROLLER_OUTPUTS.iter().map(|n| format!("controller.{n}")));
        names
    }

    /// All samples of one signal by its column name (`plant.x`, `controller.F`).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        if name == "time" {
            return Some((0..self.rows.len()).map(|k| self.time(k)).collect());
        }
        let i = Self::column_names().iter().position(|n| n == name)? - 1;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    /// Writes the CSV: header `time [s],plant.x [m],...`, one row per sample, every value in
    /// the shortest text that reads back to the same number.
    pub fn write_csv(&self, out: impl Write) -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(out);
        let header: Vec<String> = Self::column_names()
            .iter()
            .zip(&self.units)
            .map(|(n, u)| format!("{n} [{u}]"))
            .collect();
        writeln!(w, "{}", header.join(","))?;
        for (k, row) in self.rows.iter().enumerate() {
            write!(w, "{:e}", self.time(k))?;
            for v in row {
                write!(w, ",{v:e}")?;
            }
            writeln!(w)?;
        }
        w.flush()
    }

    pub fn figures(&self) -> Figures {
        let col = |i: usize| self.rows.iter().map(move |r| r[i]);
        let (theta_ref, e_theta) = (controller_col("theta_ref"), controller_col("e_theta"));
        let margin = 15f64.to_radians();
        let mut max_e = f64::NEG_INFINITY;
        for r in &self.rows {
            let th = r[theta_ref];
            if th.min(std::f64::consts::PI - th) >= margin {
                max_e = max_e.max(r[e_theta].abs());
            }
        }
        Figures {
            peak_x: max_abs(col(plant_col("x"))),
            peak_u_beam: max_abs(col(plant_col("u_beam"))),
            max_e_theta: if max_e.is_finite() { max_e } else { f64::NAN },
            peak_sigma: max_abs(col(plant_col("sigma"))),
            peak_f: max_abs(col(controller_col("F"))),
        }
    }

    /// The Python master's summary: the run line, then the figures of merit.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{}: {} at t = {} s after {}/{} steps of {} s; wall {:.3} s (loop {:.3} s, initialization {:.3} s)",
            self.name,
            self.status.label(),
            format_g(self.t_end, 6),
            self.steps,
            self.steps_planned,
            format_g(self.step_size, 6),
            self.wall_time,
            self.loop_time,
            self.init_time,
        );
        if !self.message.is_empty() {
            s += &format!("; {}", self.message);
        }
        if !self.rows.is_empty() {
            let f = self.figures();
            let ult = self.sigma_ult.map_or(String::new(), |u| {
                format!(" (sigma_ult = {:.1} MPa)", u / 1e6)
            });
            s += &format!(
                "\n  peak |x| = {} um, peak u_beam = {}, max |e_theta| (>= 15 deg from dead centres) = {} deg, \
                 max sigma = {} MPa{ult}, max |F| = {} uN",
                format_f(f.peak_x * 1e6, 4),
                format_f(f.peak_u_beam, 4),
                format_f(f.max_e_theta.to_degrees(), 5),
                format_f(f.peak_sigma / 1e6, 1),
                format_f(f.peak_f * 1e6, 2),
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_g_matches_c() {
        assert_eq!(format_g(2e-8, 6), "2e-08");
        assert_eq!(format_g(0.00015, 6), "0.00015");
        assert_eq!(format_g(0.00012, 6), "0.00012");
        assert_eq!(format_g(1.2345678e-5, 6), "1.23457e-05");
        assert_eq!(format_g(0.0, 6), "0");
        assert_eq!(format_g(123456.0, 6), "123456");
        assert_eq!(format_g(1234567.0, 6), "1.23457e+06");
        assert_eq!(format_g(1.5, 6), "1.5");
        assert_eq!(format_g(f64::NAN, 6), "nan");
    }

    #[test]
    fn csv_header_names_every_signal_with_its_unit() {
        let mut units = vec!["s".to_string()];
        units.extend((0..COLUMNS).map(|i| format!("u{i}")));
        let mut r = Record::new("t".into(), 0.0, 1e-3, 1, units);
        r.push([1.0; COLUMNS]);
        r.push([2.5e-300; COLUMNS]);
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("time [s],plant.x [u0],plant.v [u1]"));
        assert!(header.ends_with("controller.e_theta [u13]"));
        let second: Vec<f64> = lines
            .nth(1)
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(second[0], 1e-3);
        assert_eq!(second[1], 2.5e-300);
    }
}
