//! The crate's error: one variant per stage's own error, and the pipeline's.

use crate::deform::DeformError;
use crate::pipeline::Cage;
use crate::stages::{handles, improve, merge, tree, union, verify, voxel};
use thiserror::Error;

/// Everything that can go wrong. [`Error::is_input_error`] tells the input's and the
/// parameters' faults (exit code 2 in the CLI) from the tool's (exit code 1).
#[derive(Debug, Error)]
pub enum Error {
    /// The model cannot be voxelized (no volume, or a grid over the cell cap).
    #[error(transparent)]
    Voxel(#[from] voxel::VoxelError),
    /// Bad tree parameters, or nothing to build a tree from.
    #[error(transparent)]
    Tree(#[from] tree::TreeError),
    /// A solid CGAL must not see, or a failure of the exact union.
    #[error(transparent)]
    Union(#[from] union::UnionError),
    /// A bad requirement, or a failure of the exact checks themselves.
    #[error(transparent)]
    Verify(#[from] verify::VerifyError),
    /// Bad improvement parameters, or a failure in C++.
    #[error(transparent)]
    Improve(#[from] improve::ImproveError),
    /// Bad merge parameters.
    #[error(transparent)]
    Merge(#[from] merge::MergeError),
    /// Bad handle-filling parameters.
    #[error(transparent)]
    Handles(#[from] handles::HandleError),
    /// A model that cannot be bound to its cage, a bad pose or weights file.
    #[error(transparent)]
    Deform(#[from] DeformError),
    /// [`crate::Voxelized::cage`] was given other voxel parameters than the voxelization's.
    #[error("the voxel parameters differ from those the model was voxelized with; voxelize it again with them")]
    VoxelParamsMismatch,
    /// [`crate::Voxelized::refine`] on a model voxelized on one grid per cluster of parts,
    /// which has no one tree to refine.
    #[error("the model's parts are voxelized in {clusters} clusters, one grid each, so there is no one tree to refine: give the leaves in CageParams::refine to Voxelized::cage")]
    RefineClusters {
        /// Clusters of parts.
        clusters: usize,
    },
    /// The run was stopped by its [`crate::Cancel`] token.
    #[error("cancelled")]
    Cancelled,
    /// [`crate::CageParams::with_overrides`] was given fields that are not parameters, or
    /// values of the wrong kind.
    #[error("params: {0}")]
    Params(String),
    /// The cage failed verification after every repair attempt; the cage is kept for
    /// `--keep-failed`, never written as good.
    #[error("the cage failed verification after {attempts} repair attempts: {}", .failures.join(", "))]
    Unverified {
        /// Repair attempts made.
        attempts: usize,
        /// One phrase per failed check.
        failures: Vec<String>,
        /// The failed cage, with its report.
        cage: Box<Cage>,
    },
}

impl Error {
    /// True when the error comes from the input or the parameters (exit code 2), not from a
    /// failure of the tool.
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Voxel(_)
            | Error::VoxelParamsMismatch
            | Error::RefineClusters { .. }
            | Error::Params(_) => true,
            Error::Tree(e) => !matches!(e, tree::TreeError::NoVoxels),
            Error::Union(e) => matches!(e, union::UnionError::BadSolid { .. }),
            Error::Improve(e) => matches!(
                e,
                improve::ImproveError::BadParam { .. } | improve::ImproveError::Conflict(_)
            ),
            Error::Merge(_) | Error::Handles(_) => true,
            Error::Verify(e) => matches!(
                e,
                verify::VerifyError::BadClearance(_) | verify::VerifyError::BadGaps(_)
            ),
            Error::Deform(e) => e.is_input_error(),
            Error::Unverified { .. } | Error::Cancelled => false,
        }
    }
}
