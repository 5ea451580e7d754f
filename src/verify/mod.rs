//! The verification harness.
//!
//! A case is data: an entry `[[case]]` in a TOML file under `verification/` naming the check
//! it runs, what it measures, the reference it is held against, the bound and why the bound is
//! what it is. A case may expand over kernels and dimensions. `verisph verify` and `cargo test`
//! run the same cases through [`run_cases`].

pub mod catenary;
pub mod fourier;
pub mod isph;
pub mod kernels;
pub mod neighbours;
pub mod operators;
pub mod profile;
pub mod solver;
pub mod stability;

use crate::error::{Error, Result};
use crate::kernel::KernelName;
use serde::{Deserialize, Serialize};

/// The case files, embedded so that the binary verifies from any directory.
pub const CASE_FILES: &[(&str, &str)] = &[
    (
        "verification/kernels.toml",
        include_str!("../../verification/kernels.toml"),
    ),
    (
        "verification/isph.toml",
        include_str!("../../verification/isph.toml"),
    ),
    (
        "verification/neighbours.toml",
        include_str!("../../verification/neighbours.toml"),
    ),
    (
        "verification/operators.toml",
        include_str!("../../verification/operators.toml"),
    ),
    (
        "verification/validation.toml",
        include_str!("../../verification/validation.toml"),
    ),
    (
        "verification/solver.toml",
        include_str!("../../verification/solver.toml"),
    ),
    (
        "verification/catenary.toml",
        include_str!("../../verification/catenary.toml"),
    ),
    (
        "verification/boundary.toml",
        include_str!("../../verification/boundary.toml"),
    ),
    (
        "verification/stability.toml",
        include_str!("../../verification/stability.toml"),
    ),
];

/// A bound given in the case file, or derived by the check from the method's error analysis.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum BoundSpec {
    Value(f64),
    Derived(String),
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    pub name: String,
    pub check: String,
    #[serde(default)]
    pub kernels: Vec<KernelName>,
    #[serde(default)]
    pub dims: Vec<usize>,
    pub quantity: String,
    pub reference: String,
    pub bound: BoundSpec,
    pub why: String,
    #[serde(default)]
    pub params: toml::Table,
    /// Parameters that replace `params` entries under `verisph verify --full`.
    #[serde(default)]
    pub full: toml::Table,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseFile {
    case: Vec<CaseSpec>,
}

/// One expanded case: a spec with its kernel and dimension fixed.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    pub file: String,
    pub spec: CaseSpec,
    pub kernel: Option<KernelName>,
    pub dim: Option<usize>,
}

/// What a check measured.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub measured: f64,
    pub bound: f64,
    pub passed: bool,
    pub detail: String,
}

impl Outcome {
    /// Passed when `measured ≤ bound` (and both are finite).
    pub fn at_most(measured: f64, bound: f64, detail: impl Into<String>) -> Self {
        Outcome {
            measured,
            bound,
            passed: measured.is_finite() && bound.is_finite() && measured <= bound,
            detail: detail.into(),
        }
    }

    /// Passed when `measured ≥ bound` (a difference that must be detected).
    pub fn at_least(measured: f64, bound: f64, detail: impl Into<String>) -> Self {
        Outcome {
            measured,
            bound,
            passed: measured.is_finite() && measured >= bound,
            detail: detail.into(),
        }
    }

    /// Passed when `measured == bound` exactly (an exact count or order).
    pub fn exactly(measured: f64, bound: f64, detail: impl Into<String>) -> Self {
        Outcome {
            measured,
            bound,
            passed: measured == bound,
            detail: detail.into(),
        }
    }
}

/// What a check is given.
pub struct Ctx<'a> {
    pub case: &'a Case,
    pub full: bool,
}

impl Ctx<'_> {
    /// A parameter; `--full` values replace the CI ones, and a table keyed by kernel name
    /// gives a per-kernel value.
    fn param(&self, key: &str) -> Option<&toml::Value> {
        let v = if self.full {
            self.case
                .spec
                .full
                .get(key)
                .or_else(|| self.case.spec.params.get(key))
        } else {
            self.case.spec.params.get(key)
        };
        match (v, self.case.kernel) {
            (Some(toml::Value::Table(t)), Some(k)) => t.get(k.as_str()),
            (v, _) => v,
        }
    }

    fn bad(&self, key: &str, why: &str) -> Error {
        Error::Parse {
            file: self.case.file.clone(),
            message: format!(
                "case \"{}\", field params.{key}: {why}",
                self.case.spec.name
            ),
        }
    }

    pub fn f64(&self, key: &str) -> Result<f64> {
        match self.param(key) {
            Some(toml::Value::Float(v)) => Ok(*v),
            Some(toml::Value::Integer(v)) => Ok(*v as f64),
            Some(_) => Err(self.bad(key, "expected a number")),
            None => Err(self.bad(key, "missing")),
        }
    }

    /// A number that may be absent (then `default`); present with the wrong type is an error.
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64> {
        match self.param(key) {
            None => Ok(default),
            Some(_) => self.f64(key),
        }
    }

    /// A non-negative integer that may be absent (then `default`).
    pub fn usize_or(&self, key: &str, default: usize) -> Result<usize> {
        match self.param(key) {
            None => Ok(default),
            Some(_) => self.usize(key),
        }
    }

    pub fn usize(&self, key: &str) -> Result<usize> {
        match self.param(key) {
            Some(toml::Value::Integer(v)) if *v >= 0 => Ok(*v as usize),
            Some(_) => Err(self.bad(key, "expected a non-negative integer")),
            None => Err(self.bad(key, "missing")),
        }
    }

    pub fn f64_list(&self, key: &str) -> Result<Vec<f64>> {
        match self.param(key) {
            Some(toml::Value::Array(a)) => a
                .iter()
                .map(|v| match v {
                    toml::Value::Float(x) => Ok(*x),
                    toml::Value::Integer(x) => Ok(*x as f64),
                    _ => Err(self.bad(key, "expected an array of numbers")),
                })
                .collect(),
            Some(_) => Err(self.bad(key, "expected an array of numbers")),
            None => Err(self.bad(key, "missing")),
        }
    }

    pub fn str(&self, key: &str) -> Result<&str> {
        match self.param(key) {
            Some(toml::Value::String(s)) => Ok(s),
            Some(_) => Err(self.bad(key, "expected a string")),
            None => Err(self.bad(key, "missing")),
        }
    }

    /// The bound the case file gives as a number.
    pub fn bound(&self) -> Result<f64> {
        match &self.case.spec.bound {
            BoundSpec::Value(v) => Ok(*v),
            BoundSpec::Derived(_) => Err(Error::Parse {
                file: self.case.file.clone(),
                message: format!(
                    "case \"{}\", field bound: this check needs a numeric bound",
                    self.case.spec.name
                ),
            }),
        }
    }

    pub fn kernel(&self) -> Result<KernelName> {
        self.case.kernel.ok_or_else(|| Error::Parse {
            file: self.case.file.clone(),
            message: format!(
                "case \"{}\": field kernels is required",
                self.case.spec.name
            ),
        })
    }

    pub fn dim(&self) -> Result<usize> {
        match self.case.dim {
            Some(d @ 1..=3) => Ok(d),
            Some(d) => Err(Error::Parse {
                file: self.case.file.clone(),
                message: format!(
                    "case \"{}\", field dims: {d} is not 1, 2 or 3",
                    self.case.spec.name
                ),
            }),
            None => Err(Error::Parse {
                file: self.case.file.clone(),
                message: format!("case \"{}\": field dims is required", self.case.spec.name),
            }),
        }
    }
}

/// A check function.
pub type Check = fn(&Ctx) -> Result<Outcome>;

/// The registry of checks a case can name.
pub fn checks() -> Vec<(&'static str, Check)> {
    let mut v = Vec::new();
    v.extend(kernels::CHECKS.iter().copied());
    v.extend(neighbours::CHECKS.iter().copied());
    v.extend(operators::CHECKS.iter().copied());
    v.extend(solver::CHECKS.iter().copied());
    v.extend(catenary::CHECKS.iter().copied());
    v.extend(isph::CHECKS.iter().copied());
    v.extend(stability::CHECKS.iter().copied());
    v
}

/// Parse one case file and expand it over kernels and dimensions.
pub fn parse_case_file(file: &str, text: &str) -> Result<Vec<Case>> {
    let parsed: CaseFile = toml::from_str(text).map_err(|e| Error::Parse {
        file: file.to_string(),
        message: e.to_string(),
    })?;
    let registry = checks();
    let mut out = Vec::new();
    for spec in parsed.case {
        if !registry.iter().any(|(n, _)| *n == spec.check) {
            let names: Vec<&str> = registry.iter().map(|(n, _)| *n).collect();
            return Err(Error::Parse {
                file: file.to_string(),
                message: format!(
                    "case \"{}\", field check: unknown check \"{}\"; known checks: {}",
                    spec.name,
                    spec.check,
                    names.join(", ")
                ),
            });
        }
        let kernels: Vec<Option<KernelName>> = if spec.kernels.is_empty() {
            vec![None]
        } else {
            spec.kernels.iter().copied().map(Some).collect()
        };
        let dims: Vec<Option<usize>> = if spec.dims.is_empty() {
            vec![None]
        } else {
            spec.dims.iter().copied().map(Some).collect()
        };
        for k in &kernels {
            for d in &dims {
                let mut name = spec.name.clone();
                let mut tags = Vec::new();
                if let Some(k) = k {
                    tags.push(k.to_string());
                }
                if let Some(d) = d {
                    tags.push(format!("{d}d"));
                }
                if !tags.is_empty() {
                    name = format!("{name}[{}]", tags.join(","));
                }
                out.push(Case {
                    name,
                    file: file.to_string(),
                    spec: spec.clone(),
                    kernel: *k,
                    dim: *d,
                });
            }
        }
    }
    Ok(out)
}

/// Every case of every embedded file.
pub fn all_cases() -> Result<Vec<Case>> {
    let mut out = Vec::new();
    for (file, text) in CASE_FILES {
        out.extend(parse_case_file(file, text)?);
    }
    Ok(out)
}

/// The result of one case, as `--json` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    pub name: String,
    pub passed: bool,
    pub measured: f64,
    pub bound: f64,
    pub detail: String,
    /// Wall time of the case (shown in the table, not in the JSON document).
    #[serde(skip)]
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub cases: Vec<CaseResult>,
    pub passed: usize,
    pub failed: usize,
}

/// Run one case; an error inside the check is a failure whose detail is the error.
pub fn run_case(case: &Case, full: bool) -> CaseResult {
    let registry = checks();
    let check = registry
        .iter()
        .find(|(n, _)| *n == case.spec.check)
        .map(|(_, c)| *c);
    let ctx = Ctx { case, full };
    let start = std::time::Instant::now();
    let outcome = match check {
        Some(c) => c(&ctx),
        None => Err(Error::UnknownCheck(case.spec.check.clone())),
    };
    match outcome {
        Ok(o) => CaseResult {
            name: case.name.clone(),
            passed: o.passed,
            measured: o.measured,
            bound: o.bound,
            detail: o.detail,
            seconds: start.elapsed().as_secs_f64(),
        },
        Err(e) => CaseResult {
            name: case.name.clone(),
            passed: false,
            measured: f64::NAN,
            bound: f64::NAN,
            detail: format!("error: {e}"),
            seconds: start.elapsed().as_secs_f64(),
        },
    }
}

/// Select cases by name: a case runs when its name contains any of `filters` (all when empty).
/// A filter that matches nothing is an error.
pub fn select(cases: Vec<Case>, filters: &[String]) -> Result<Vec<Case>> {
    if filters.is_empty() {
        return Ok(cases);
    }
    for f in filters {
        if !cases.iter().any(|c| c.name.contains(f.as_str())) {
            return Err(Error::NoMatchingCase(f.clone()));
        }
    }
    Ok(cases
        .into_iter()
        .filter(|c| filters.iter().any(|f| c.name.contains(f.as_str())))
        .collect())
}

/// Run cases in order, calling `each` after every case (for progress output).
pub fn run_cases(cases: &[Case], full: bool, mut each: impl FnMut(&CaseResult)) -> Report {
    let mut results = Vec::with_capacity(cases.len());
    for c in cases {
        let r = run_case(c, full);
        each(&r);
        results.push(r);
    }
    let passed = results.iter().filter(|r| r.passed).count();
    Report {
        failed: results.len() - passed,
        passed,
        cases: results,
    }
}

/// One table row.
pub fn format_row(r: &CaseResult) -> String {
    format!(
        "{:<58} {:>11} {:>11}  {}  {:>6.2}s  {}",
        r.name,
        fmt_num(r.measured),
        fmt_num(r.bound),
        if r.passed { "pass" } else { "FAIL" },
        r.seconds,
        r.detail
    )
}

pub fn table_header() -> String {
    format!(
        "{:<58} {:>11} {:>11}  {}  {:>7}  {}",
        "case", "measured", "bound", "verdict", "time", "detail"
    )
}

/// A table number: four decimals in [1e-3, 1e5), else e-notation with three decimals; — for NaN.
pub fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_nan() {
        "—".into()
    } else if x.abs() >= 1e-3 && x.abs() < 1e5 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// Run a const-generic expression for a runtime dimension 1, 2 or 3.
#[macro_export]
macro_rules! with_dim {
    ($dim:expr, $d:ident => $body:expr) => {
        match $dim {
            1 => {
                const $d: usize = 1;
                $body
            }
            2 => {
                const $d: usize = 2;
                $body
            }
            _ => {
                const $d: usize = 3;
                $body
            }
        }
    };
}
