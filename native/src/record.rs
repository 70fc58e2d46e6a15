//! The signals of one closed-loop run, sampled at the communication points t_0 .. t_n (SI
//! units), with the CSV the Python master writes (same columns and header) and the summary
//! figures of the master contract.

use crate::contract::{Contract, Role, contract};
use std::fmt::Write as _;
use std::io::Write;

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
    /// The master's own warnings (model mismatch, step size), each one line.
    pub master_warnings: Vec<String>,
    /// The order of the force's derivatives passed, and the plant's steps per communication step.
    pub derivative_order: usize,
    pub substeps: usize,
    /// The FMUs whose outputs each sample holds, in this order (the plant and the controller,
    /// and the actuator in a three-FMU case).
    pub roles: &'static [Role],
    /// Samples one after the other, each the outputs of `roles` as the contract lists them
    /// ([`Contract::width_of`] values).
    samples: Vec<f64>,
    width: usize,
    /// Unit of time and of each signal, for the CSV header.
    pub units: Vec<String>,
    /// The figures' limits read after initialization (one per figure; `None`: no limit, or
    /// the FMU has none).
    pub limits: Vec<Option<f64>>,
    /// Whole run: unpacking (when done here), instantiation, initialization, loop, freeing [s].
    pub wall_time: f64,
    /// Instantiation to the end of initialization [s].
    pub init_time: f64,
    /// The stepping loop, through the last exchange and fmi2Terminate [s].
    pub loop_time: f64,
}

impl Record {
    /// An empty record of samples of the outputs of `roles`; [`Record::plan`] reserves them.
    pub fn new(
        name: String,
        start_time: f64,
        step_size: f64,
        roles: &'static [Role],
        units: Vec<String>,
    ) -> Self {
        Record {
            name,
            start_time,
            step_size,
            steps: 0,
            steps_planned: 0,
            status: Status::Ok,
            t_end: start_time,
            message: String::new(),
            warnings: 0,
            master_warnings: Vec::new(),
            derivative_order: 0,
            substeps: 1,
            samples: Vec::new(),
            width: contract().width_of(roles),
            roles,
            units,
            limits: Vec::new(),
            wall_time: 0.0,
            init_time: 0.0,
            loop_time: 0.0,
        }
    }

    /// Plans `steps` steps: reserves their n + 1 samples, so recording allocates nothing.
    pub fn plan(&mut self, steps: usize) {
        self.steps_planned = steps;
        self.samples.reserve_exact((steps + 1) * self.width);
    }

    /// Appends one sample that `fill` writes; when `fill` fails the sample is dropped.
    #[inline]
    pub fn push_with<E>(
        &mut self,
        fill: impl FnOnce(&mut [f64]) -> Result<(), E>,
    ) -> Result<(), E> {
        let start = self.samples.len();
        self.samples.resize(start + self.width, 0.0);
        let filled = fill(&mut self.samples[start..]);
        if filled.is_err() {
            self.samples.truncate(start);
        }
        filled
    }

    /// Appends one sample.
    pub fn push(&mut self, sample: &[f64]) {
        assert_eq!(
            sample.len(),
            self.width,
            "a sample of {} values",
            self.width
        );
        self.samples.extend_from_slice(sample);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len() / self.width.max(1)
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The samples, one slice of [`Contract::width_of`] the record's roles values each.
    pub fn rows(&self) -> std::slice::ChunksExact<'_, f64> {
        self.samples.chunks_exact(self.width.max(1))
    }

    /// All samples, one after the other.
    pub fn samples(&self) -> &[f64] {
        &self.samples
    }

    pub fn ok(&self) -> bool {
        matches!(self.status, Status::Ok | Status::Warning)
    }

    /// Time of sample k [s].
    pub fn time(&self, k: usize) -> f64 {
        self.start_time + k as f64 * self.step_size
    }

    /// The CSV's columns: `time`, then the outputs of the record's roles (`plant.x`, ...).
    pub fn column_names(&self) -> Vec<String> {
        contract().column_names_of(self.roles)
    }

    /// All samples of one signal by its column name (`time`, `plant.x`, `controller.F`,
    /// `actuator.i`).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.column_names().iter().position(|n| n == name)?;
        if i == 0 {
            return Some((0..self.len()).map(|k| self.time(k)).collect());
        }
        Some(self.rows().map(|r| r[i - 1]).collect())
    }

    /// Writes the CSV: header `time [s],plant.x [m],...`, one row per sample, every value in
    /// the shortest text that reads back to the same number (`1.2e-4`).
    pub fn write_csv(&self, out: impl Write) -> std::io::Result<()> {
        let mut w = csv::Writer::from_writer(out);
        let header = self
            .column_names()
            .into_iter()
            .zip(&self.units)
            .map(|(n, u)| format!("{n} [{u}]"));
        w.write_record(header)?;
        let mut cell = String::new();
        let mut field = |w: &mut csv::Writer<_>, v: f64| {
            cell.clear();
            let _ = write!(cell, "{v:e}");
            w.write_field(&cell)
        };
        for (k, row) in self.rows().enumerate() {
            field(&mut w, self.time(k))?;
            for &v in row {
                field(&mut w, v)?;
            }
            w.write_record(None::<&[u8]>)?;
        }
        w.flush()
    }

    /// The contract's figures [SI], in its order: max |signal| over the samples (those away
    /// from the dead centres where the figure says so; NaN if there are none).
    pub fn figures(&self) -> Vec<f64> {
        figures_of(contract(), self.rows())
    }

    /// The summary: the run line (as the Python master has it, with this master's timers),
    /// then the contract's figures.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{}: {} at t = {:e} s after {}/{} steps of {:e} s{}{}; wall {:.3} s (loop {:.3} s, initialization {:.3} s)",
            self.name,
            self.status.label(),
            self.t_end,
            self.steps,
            self.steps_planned,
            self.step_size,
            if self.derivative_order > 0 {
                format!(", force derivatives to order {}", self.derivative_order)
            } else {
                String::new()
            },
            if self.substeps > 1 {
                format!(", {} plant sub-steps each", self.substeps)
            } else {
                String::new()
            },
            self.wall_time,
            self.loop_time,
            self.init_time,
        );
        if !self.message.is_empty() {
            s += &format!("; {}", self.message);
        }
        if !self.is_empty() {
            let parts: Vec<String> = contract()
                .figures
                .iter()
                .zip(self.figures())
                .enumerate()
                .map(|(i, (f, value))| {
                    let mut part = format!("{} = {}", f.label, f.text(value));
                    if let (Some((label, _)), Some(Some(limit))) = (&f.limit, self.limits.get(i)) {
                        part += &format!(" ({label} = {})", f.text(*limit));
                    }
                    part
                })
                .collect();
            s += &format!("\n  {}", parts.join(", "));
        }
        s
    }
}

/// The figures of `contract` over `rows` (each a sample as [`Record::rows`] gives them).
pub fn figures_of<'a>(
    contract: &Contract,
    rows: impl Iterator<Item = &'a [f64]> + Clone,
) -> Vec<f64> {
    let dead = contract
        .column(&contract.dead_centre_signal)
        .expect("a recorded signal (checked when read)");
    let margin = contract.dead_centre_margin_deg.to_radians();
    contract
        .figures
        .iter()
        .map(|f| {
            let i = contract.column(&f.signal).expect("a recorded signal");
            let j = f
                .minus
                .as_ref()
                .map(|m| contract.column(m).expect("a recorded signal"));
            let max = rows
                .clone()
                .filter(|r| {
                    !f.away_from_dead_centres
                        || r[dead].min(std::f64::consts::PI - r[dead]) >= margin
                })
                .fold(f64::NEG_INFINITY, |m, r| {
                    m.max((r[i] - j.map_or(0.0, |j| r[j])).abs())
                });
            if max == f64::NEG_INFINITY {
                f64::NAN
            } else {
                max
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_header_names_every_signal_with_its_unit() {
        let width = contract().width();
        let mut units = vec!["s".to_string()];
        units.extend((0..width).map(|i| format!("u{i}")));
        let mut r = Record::new("t".into(), 0.0, 1e-3, &Role::PAIR, units);
        r.plan(1);
        r.push(&vec![1.0; width]);
        r.push(&vec![2.5e-300; width]);
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("time [s],plant.x [u0],plant.v [u1]"));
        assert!(header.contains(",controller.e_theta [u13],"));
        assert!(header.ends_with(&format!("controller.V_cmd [u{}]", width - 1)));
        let second: Vec<f64> = lines
            .nth(1)
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(second[0], 1e-3);
        assert_eq!(second[1], 2.5e-300);
    }

    #[test]
    fn a_three_fmu_record_has_the_actuators_columns_last() {
        let c = contract();
        let width = c.width_of(&Role::ALL);
        let units = vec!["u".to_string(); width + 1];
        let mut r = Record::new("t".into(), 0.0, 1e-3, &Role::ALL, units);
        let row: Vec<f64> = (0..width).map(|i| i as f64).collect();
        r.push(&row);
        assert_eq!(r.column("actuator.i"), Some(vec![(c.width() + 1) as f64]));
        assert_eq!(
            r.column("controller.F"),
            Some(vec![c.plant_outputs.len() as f64])
        );
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let header = text.lines().next().unwrap();
        assert!(
            header.ends_with(
                ",controller.V_cmd [u],actuator.F [u],actuator.i [u],actuator.V [u],actuator.P [u]"
            ),
            "{header}"
        );
    }

    #[test]
    fn a_header_cell_with_a_comma_is_quoted() {
        let width = contract().width();
        let mut units = vec!["s".to_string(), "N,m".to_string()];
        units.extend((1..width).map(|_| "1".to_string()));
        let mut r = Record::new("t".into(), 0.0, 1e-3, &Role::PAIR, units);
        r.push(&vec![0.0; width]);
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(
            text.starts_with("time [s],\"plant.x [N,m]\",plant.v [1]"),
            "{text}"
        );
        let zeros = vec!["0e0"; width + 1].join(",");
        assert!(text.ends_with(&format!("\n{zeros}\n")), "{text}");
    }

    /// A record of `theta_ref`, the plant's `theta`, the controller's `e_theta` and `x` samples
    /// (the rest 0) by the contract's columns.
    fn record(samples: &[(f64, f64, f64, f64)]) -> Record {
        let c = contract();
        let col = |s: &str| {
            c.column(&crate::contract::Signal::parse(s).unwrap())
                .unwrap()
        };
        let mut r = Record::new("t".into(), 0.0, 1e-3, &Role::PAIR, vec![]);
        for &(theta_ref, theta, e_theta, x) in samples {
            let mut row = vec![0.0; c.width()];
            row[col("controller.theta_ref")] = theta_ref;
            row[col("plant.theta")] = theta;
            row[col("controller.e_theta")] = e_theta;
            row[col("plant.x")] = x;
            r.push(&row);
        }
        r
    }

    #[test]
    fn the_angle_error_is_the_plants_and_counts_only_away_from_the_dead_centres() {
        let deg = std::f64::consts::PI / 180.0;
        // The controller believes 0.01 rad at 90 deg; the plant is 0.25 rad behind there.
        let r = record(&[
            (10.0 * deg, 10.0 * deg - 0.5, 0.5, -3e-6),
            (90.0 * deg, 90.0 * deg - 0.25, 0.01, 2e-6),
            (170.0 * deg, 170.0 * deg - 0.7, 0.7, 1e-6),
        ]);
        let names: Vec<&str> = contract().figures.iter().map(|f| f.name.as_str()).collect();
        let f = r.figures();
        let at = |n: &str| f[names.iter().position(|m| *m == n).unwrap()];
        assert_eq!(at("max_e_theta"), 90.0 * deg - (90.0 * deg - 0.25));
        assert_eq!(at("max_e_theta_controller"), 0.01);
        assert_eq!(at("peak_x"), 3e-6);
        let near = record(&[(1.0 * deg, 0.0, 0.5, 0.0), (179.0 * deg, 0.0, 0.5, 0.0)]);
        let f = near.figures();
        assert!(f[names.iter().position(|m| *m == "max_e_theta").unwrap()].is_nan());
        let summary = near.summary();
        assert!(
            summary
                .contains("max |theta_ref - plant.theta| (>= 15 deg from dead centres) = nan deg"),
            "{summary}"
        );
        assert!(summary.contains(
            "controller's estimate max |e_theta| (>= 15 deg from dead centres) = nan deg"
        ));
    }
}
