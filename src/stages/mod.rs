//! The stages of the pipeline, one module each, in the order [`crate::pipeline`] runs them.
//! Each has one parameter struct (`Default` = this project's values, the paper's where a field
//! says so), one error type, and one entry function from a typed input to a typed output; none
//! prints, reads globals or touches files.
//!
//! | stage | paper | entry |
//! |---|---|---|
//! | [`voxel`] | 2.1 | [`voxel::voxelize`] |
//! | [`tree`] (with [`tree::slicing`]) | 2.2, 2.3, 3.1, 3.2 | [`tree::build_tree`] |
//! | [`tree`], local modification | 3.4, Fig. 18 | [`tree::refine_tree`] |
//! | [`merge`] | 2.4, Alg. 2 | [`merge::register_and_merge`] |
//! | [`handles`] | ours | [`handles::fill_handles`] |
//! | [`union`] | 2.4 | [`union::union_solids`] |
//! | [`improve`] | 2.5 (and ours) | [`improve::improve`] |
//! | [`verify`] | ours | [`verify::verify_with`] |
//! | [`metrics`] | 4, Table 1 | [`metrics::measure`] |
//! | [`provenance`] | ours | [`provenance::provenance`] |

pub mod handles;
pub mod improve;
pub mod merge;
pub mod metrics;
pub(crate) mod model;
pub mod provenance;
pub mod tree;
pub mod union;
pub mod verify;
pub mod voxel;
