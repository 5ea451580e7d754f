//! The CLI's observer of a run: a progress bar with ETA on a terminal (indicatif), plain log
//! lines otherwise, and the run's warnings on stderr.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use verisph::diagnostics::Row;

pub struct Progress {
    bar: Option<ProgressBar>,
    end: f64,
    /// Set once the run opened its output folder (nothing is written before).
    pub opened: Option<std::path::PathBuf>,
}

impl Progress {
    pub fn new(end: f64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {percent}% ETA {eta} {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Progress {
            bar,
            end,
            opened: None,
        }
    }

    fn update(&self, t: f64, row: Option<&Row>) {
        let end = self.end;
        match (&self.bar, row) {
            (Some(b), Some(r)) => {
                b.set_position((1000.0 * t / end).min(1000.0) as u64);
                b.set_message(format!(
                    "t = {t:.4} / {end}, step {}, dt {:.2e} ({})",
                    r.step, r.dt, r.dt_limiter
                ));
            }
            (None, Some(r)) => eprintln!(
                "t = {t:.5} s  step {}  dt {:.3e} ({})  E_kin {:.4e}  E_total {:.6e}  max|v| {:.4}",
                r.step, r.dt, r.dt_limiter, r.kinetic_energy, r.total_energy, r.speed_max
            ),
            _ => {}
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl verisph::sim::Observer for Progress {
    fn output_opened(&mut self, dir: &std::path::Path) {
        self.opened = Some(dir.to_path_buf());
    }

    fn frame(&mut self, t: f64, _end: f64, row: &Row) {
        self.update(t, Some(row));
    }

    fn warning(&mut self, message: &str) {
        match &self.bar {
            Some(b) => b.suspend(|| eprintln!("warning: {message}")),
            None => eprintln!("warning: {message}"),
        }
    }
}
