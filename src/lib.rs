//! obbcage: automatic cage generation by improved OBBs (Xian, Lin, Gao, *Automatic cage
//! generation by improved OBBs for mesh deformation*, The Visual Computer 28(1), 2012), with an
//! exact CGAL union and a verified result.
//!
//! The pipeline ([`pipeline`], in the order of Alg. 1), one module per stage in [`stages`]:
//!
//! 1. [`stages::voxel`]: voxelize the model in its initial frame, classify feature / inner /
//!    outer voxels, and form the point set P (paper 2.1);
//! 2. [`stages::tree`]: build the OBB tree: PCA boxes ([`obb`]) split by the slicing rule
//!    ([`stages::tree::slicing`], 2.2, 3.2) until the termination condition holds (2.3, 3.1);
//! 3. [`stages::merge`]: register and merge adjacent boxes of similar orientation and size
//!    (2.4, Alg. 2); then [`stages::handles`] (ours) adds filler boxes where the boxes run
//!    around empty space, so that the cage's genus is at most the model's ([`Mesh::genus`]);
//! 4. [`stages::union`]: unite the solids exactly (CGAL Nef polyhedra) and keep the outer shell
//!    of each solid part (2.4);
//! 5. [`stages::improve`]: the paper's cap splits, needle collapses and high-valence flips
//!    (2.5), then this project's short-edge collapses, vertex budget, tightening, refinement
//!    and rebalancing, every operation guarded by exact checks;
//! 6. [`stages::verify`]: check the rounded cage exactly: closed, oriented 2-manifold, no
//!    self-intersection, no contact with the model, model strictly inside (ours);
//! 7. [`stages::metrics`]: the paper's Table 1 figures (4) and ours;
//! 8. [`stages::provenance`]: which solid made each cage vertex and triangle.
//!
//! [`generate_cage`] runs it all with [`CageParams`]: `CageParams::default()` is this project's
//! best pipeline, and each parameter's documentation says whether its value is the paper's or
//! ours, and why. [`Voxelized`] keeps stage 1 to make several cages from one voxelization, and
//! [`generate_levels`] uses it for hierarchical cages (3.5, Fig. 12); [`Voxelized::refine`]
//! slices chosen leaves of a cage's tree further, the local modification of 3.4, Fig. 18
//! ([`RefineParams`], also in [`CageParams`]). [`io`] reads and writes
//! OBJ, OFF, PLY and STL.
//!
//! Beside the pipeline: [`check::check`] verifies and measures any cage, made here or
//! elsewhere, exactly as the pipeline does its own; [`preview`] draws a cage, its solids and the
//! model into one PNG, on the CPU; [`distance`] is the sampled two-sided Hausdorff distance
//! between two surfaces; [`wrap`] is CGAL's alpha wrap of the model, a baseline to compare cages
//! with (`examples/compare.rs`); [`voxel_cage`] is the voxel-surface cage of the paper's Fig. 13,
//! another baseline (`examples/fig13.rs`).
//!
//! Cargo features, all on by default: `cli` (the `obbcage` binary, with `preview` and
//! `baselines`), `preview` ([`preview`] and the `png` dependency) and `baselines` ([`wrap`] and
//! [`voxel_cage`]; without it CGAL's alpha wrap is not compiled).
//! `--no-default-features` leaves the library: the pipeline, the checks, the deformation and
//! the file formats.
//!
//! With the cage ([`deform`], the paper's section 4): [`Weights`] binds a model to its rest cage
//! once, by Green or mean value [`Coordinates`], and applies to each pose of the cage.
//!
//! ```no_run
//! let model = obbcage::io::read_mesh("models/homer.off".as_ref())?;
//! let cage = obbcage::generate_cage(&model, &obbcage::CageParams::default())?;
//! obbcage::io::write_mesh("homer.cage.obj".as_ref(), &cage.mesh)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Point clouds (a file with vertices and no faces, or `.xyz` text) go through the same
//! pipeline (3.3): their point voxels are sealed by a closing before the flood fill, and every
//! point is a probe of the exact checks; [`sample`] makes clouds from meshes.
//!
//! An open model is closed for the voxelization (2.1, 3.7): its boundary loops are filled by
//! fans ([`stages::voxel::holes`]), used only to find the inside; the cage is verified against
//! the model as given.
//!
//! A model whose connected parts lie far apart (ours) is voxelized on one grid per cluster of
//! parts ([`stages::voxel::parts`], [`VoxelParams::parts`]): each cluster goes through the
//! whole pipeline, and the cages are joined into one and verified as one against the whole
//! model ([`RunInfo::parts`] says how each cluster was handled), instead of one box around all.
//!
//! Known limitations: the cage of an open model is not that of the model closed by hand: a
//! horse with a quarter of its triangles cut away gets a cage 1.8% larger than the closed
//! horse's at the default resolution but 5.7% smaller at the median of resolutions 40 to 56,
//! with fewer boxes; filled, the
//! open shark gets fewer boxes and a looser cage than when its inside leaked
//! (`VoxelParams::fill_holes` off gives that one); a model nested inside a cavity of another
//! part of itself gets a cage for each; a point cloud is voxelized on one grid, however far
//! apart its points lie; cages have more boxes than the paper's (docs/paper.md, Table 1).

#![warn(missing_docs)]
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0.0)` is how this crate says \"not positive, or NaN\": the NaN is the point"
)]

pub mod check;
#[cfg(feature = "baselines")]
pub mod corefine;
pub mod deform;
pub mod distance;
pub mod io;
pub mod mesh;
pub mod obb;
pub mod pipeline;
#[cfg(feature = "preview")]
pub mod preview;
pub mod report;
pub mod sample;
pub mod stages;
#[cfg(feature = "baselines")]
pub mod voxel_cage;
#[cfg(feature = "baselines")]
pub mod wrap;

mod error;
mod ffi;
#[cfg(test)]
mod testshapes;

pub use deform::{Coordinates, DeformError, DeformParams, Precision, Row, Weights};
pub use error::Error;
pub use mesh::{Mesh, MeshError};
pub use pipeline::{
    generate_cage, generate_cage_with, generate_levels, Backends, Cage, CageParams, Cancel,
    ClusterInfo, Control, Execution, Levels, PartsInfo, Profile, Progress, RepairParams, RunInfo,
    Timings, Voxelized,
};
pub use stages::improve::{ImproveParams, ShrinkParams, Tightening};
pub use stages::merge::MergeParams;
pub use stages::metrics::gaps::GapParams;
pub use stages::tree::{RefineParams, SplitRule, TreeParams};
pub use stages::verify::{verify, Verification, VerifyParams};
pub use stages::voxel::parts::Parts;
pub use stages::voxel::{VoxelParams, VoxelSize};
