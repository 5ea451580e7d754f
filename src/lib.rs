//! verisph: a verification-first Smoothed Particle Hydrodynamics toolkit.
//!
//! The method follows the dissertation digested in `SPEC.md` (equation numbers are the
//! dissertation's); where its printed equations are wrong the correct form is the default and the
//! printed one a named variant, so that the verification suite ([`verify`]) can measure the
//! difference.

// Index loops over the D components of a vector read as the formulas do.
#![allow(clippy::needless_range_loop)]
// No panic on bad input (issue 13): the library returns errors; `unwrap`/`expect` only in tests.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::todo,
        clippy::unimplemented
    )
)]

pub mod alloc_stats;
pub mod boundary;
pub mod compare;
pub mod diagnostics;
pub mod error;
pub mod exact;
pub mod geometry;
pub mod implicit;
pub mod integrate;
pub mod kernel;
pub mod lanes;
pub mod lattice;
pub mod neighbours;
pub mod ops;
pub mod output;
pub mod pairs;
pub mod paper;
pub mod particles;
pub mod physics;
pub mod plot;
pub mod probes;
pub mod quadrature;
pub mod reference;
pub mod scene;
pub mod schemes;
pub mod sim;
pub mod study;
pub mod validation;
pub mod verify;

pub use error::{Error, Result};
