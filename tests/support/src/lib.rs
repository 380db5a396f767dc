//! What obbcage's tests and examples share, so that neither includes the other's files: the
//! models they run by name ([`catalogue`], read from `models/catalogue.txt`), the paper's Table 1
//! ([`paper`]), models made here ([`spheres`], and [`holes`] cut into a shipped one), and the
//! examples' command line and plots ([`examples`], [`plot`]), and the fuzz harness ([`fuzz`]).
//!
//! A dev-only crate of the workspace (`publish = false`): the library does not depend on it.
#![warn(missing_docs)]

pub mod catalogue;
pub mod examples;
pub mod fuzz;
pub mod holes;
pub mod paper;
pub mod plot;
pub mod spheres;

use std::path::PathBuf;

/// The models shipped in the repository (`models/`, provenance in `models/SOURCES.md`).
pub fn models() -> PathBuf {
    // This crate is tests/support/ of the repository.
    let support = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    support
        .ancestors()
        .nth(2)
        .expect("the repository")
        .join("models")
}
