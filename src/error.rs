//! Typed errors. Every error names what it is about (file, line, field, particle) and why.

use std::fmt;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    #[error("particle {particle}: position {position} is not finite")]
    NonFinitePosition { particle: usize, position: String },

    #[error("particle {particle}: position {position} lies outside the domain {domain}")]
    OutsideDomain {
        particle: usize,
        position: String,
        domain: String,
    },

    #[error("invalid domain: {0}")]
    InvalidDomain(String),

    #[error("{file}: {message}")]
    Parse { file: String, message: String },

    #[error("{0}")]
    Invalid(String),

    #[error("the pressure Poisson solve failed: {0}")]
    Solver(String),

    #[error("the run went unstable: {0}")]
    Unstable(Box<Instability>),

    #[error("aborted after {frames} frames, as asked (the recording is left unfinished)")]
    Aborted { frames: usize },

    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, Error>;

/// What the stability guard reports when it stops a run.
#[derive(Clone, Debug)]
pub struct Instability {
    pub step: u64,
    pub t: f64,
    pub particles: Vec<usize>,
    pub quantity: String,
    pub value: String,
    pub cause: String,
}

impl fmt::Display for Instability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shown: Vec<String> = self
            .particles
            .iter()
            .take(5)
            .map(|p| p.to_string())
            .collect();
        write!(
            f,
            "at step {}, t = {:.6e} s: {} = {} (particle{} {}{}); likely cause: {}",
            self.step,
            self.t,
            self.quantity,
            self.value,
            if self.particles.len() == 1 { "" } else { "s" },
            shown.join(", "),
            if self.particles.len() > 5 {
                format!(" and {} more", self.particles.len() - 5)
            } else {
                String::new()
            },
            self.cause
        )
    }
}
