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

    #[error("the neighbour search radius must be finite and positive, got {radius}")]
    SearchRadius { radius: f64 },

    #[error("{count} points to search: more than 2^32 − 1")]
    TooManyParticles { count: usize },

    #[error("{at}: [[block]] {block}: {reason}")]
    Block {
        /// `file:line` of the block's header, or the scene's name.
        at: String,
        /// 1-based, in file order.
        block: usize,
        reason: String,
    },

    #[error("unknown wall model \"{0}\"")]
    UnknownModel(String),

    #[error("no embedded reference file {0}")]
    MissingReference(String),

    #[error("the scene has no reference.{key}: the check compares against it")]
    NoSceneReference { key: &'static str },

    #[error("plot {path}: {reason}")]
    Plot { path: String, reason: String },

    #[error("kernel {kernel} is not piecewise polynomial: no exact check")]
    NotPiecewisePolynomial { kernel: String },

    #[error("unknown check {0}")]
    UnknownCheck(String),

    #[error("no verification case matches \"{0}\" (see `verisph verify --list`)")]
    NoMatchingCase(String),

    #[error("case field {key} = {value:?}: expected {expected}")]
    CaseField {
        key: &'static str,
        value: String,
        expected: &'static str,
    },

    #[error("the thread pool could not be built: {0}")]
    ThreadPool(String),

    #[error("{field}: {reason}")]
    Setting { field: String, reason: String },

    #[error("interrupted at step {step}, t = {t:.6e} s{}", match checkpoint { Some(d) => format!(": checkpoint written; go on with `verisph run --resume {d}`"), None => " (no output folder: nothing to resume from)".to_string() })]
    Interrupted {
        t: f64,
        step: u64,
        checkpoint: Option<String>,
    },

    #[error("internal error (a bug, please report it): {0}")]
    Internal(&'static str),

    #[error("the pressure Poisson solve failed: {0}")]
    Solver(Box<SolverFailure>),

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

/// Why a pressure Poisson solve failed, with its figures.
#[derive(Clone, Debug)]
pub struct SolverFailure {
    /// The linear solver (`lu`, `bicgstab`, `cg`).
    pub solver: &'static str,
    /// Unknowns of the system.
    pub unknowns: usize,
    pub kind: SolverFailureKind,
}

#[derive(Clone, Debug)]
pub enum SolverFailureKind {
    /// The right-hand side is not finite (the predicted velocities blew up).
    NonFiniteRhs,
    /// The triplets did not make a matrix.
    Assembly(String),
    /// The sparse LU failed (symbolic or numeric).
    Factorisation(String),
    /// The iterative solver stopped without meeting its test.
    NotConverged {
        iterations: usize,
        residual: f64,
        tolerance: f64,
        detail: String,
    },
    /// The true relative residual ‖b − Ax‖/‖b‖ is above the limit.
    Residual {
        residual: f64,
        limit: f64,
        iterations: usize,
    },
}

impl SolverFailure {
    /// The error of a failed solve.
    pub fn error(solver: &'static str, unknowns: usize, kind: SolverFailureKind) -> Error {
        Error::Solver(Box::new(SolverFailure {
            solver,
            unknowns,
            kind,
        }))
    }
}

impl fmt::Display for SolverFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (s, n) = (self.solver, self.unknowns);
        match &self.kind {
            SolverFailureKind::NonFiniteRhs => write!(
                f,
                "the right-hand side of the {n}-unknown pressure equation is not finite (the predicted velocities blew up)"
            ),
            SolverFailureKind::Assembly(e) => {
                write!(f, "assembling the {n}×{n} pressure matrix: {e}")
            }
            SolverFailureKind::Factorisation(e) => write!(
                f,
                "sparse LU of the {n}×{n} pressure matrix failed: {e} (a fluid region with no free-surface particle makes the matrix singular)"
            ),
            SolverFailureKind::NotConverged {
                iterations,
                residual,
                tolerance,
                detail,
            } => write!(
                f,
                "{s} did not converge within {iterations} iterations: true relative residual {residual:.3e} (tolerance {tolerance:.1e}); {detail}"
            ),
            SolverFailureKind::Residual {
                residual,
                limit,
                iterations,
            } => write!(
                f,
                "{s}: true relative residual ‖b − AP‖/‖b‖ = {residual:.3e} above {limit:.1e} after {iterations} iterations ({n} unknowns)"
            ),
        }
    }
}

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
        let which = if self.particles.is_empty() {
            String::new()
        } else {
            format!(
                " (particle{} {}{})",
                if self.particles.len() == 1 { "" } else { "s" },
                shown.join(", "),
                if self.particles.len() > 5 {
                    format!(" and {} more", self.particles.len() - 5)
                } else {
                    String::new()
                }
            )
        };
        write!(
            f,
            "at step {}, t = {:.6e} s: {} = {}{which}; likely cause: {}",
            self.step, self.t, self.quantity, self.value, self.cause
        )
    }
}
