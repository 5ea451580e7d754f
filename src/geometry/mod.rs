//! Wall geometry, separate from the boundary models that act through it.

pub mod catenary;
