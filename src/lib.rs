//! obbcage: automatic cage generation by improved OBBs (Xian, Lin, Gao, The Visual Computer
//! 28(1), 2012), with an exact CGAL union and a verified result.
//!
//! The pipeline, one module per stage:
//!
//! 1. [`voxel`]: voxelize the model in its initial frame, classify feature / inner / outer
//!    voxels, and form the point set P (paper 2.1);
//! 2. [`tree`]: build the OBB tree with the improved slicing rule and the termination
//!    condition (2.2, 2.3, 3.1);
//! 3. [`merge`]: register and merge adjacent boxes of similar orientation and size (2.4,
//!    Alg. 2);
//! 4. [`union`]: unite the solids exactly (CGAL Nef polyhedra) and keep the outer
//!    shell of each solid part (2.4);
//! 5. [`improve`]: split caps, collapse needles and flip edges at high-valence vertices, every
//!    operation guarded by exact checks (2.5);
//! 6. [`verify`]: check the rounded cage exactly: closed, oriented 2-manifold, no
//!    self-intersection, no contact with the model, model strictly inside;
//! 7. [`metrics`]: the paper's Table 1 figures.
//!
//! Beside the pipeline: [`distance`], the sampled two-sided Hausdorff distance between two
//! surfaces, and [`wrap`], CGAL's alpha wrap of the model as a baseline to compare cages with
//! (`examples/compare.rs`).
//!
//! Known limitations: point clouds are refused; an open model gets a cage, but its inner voxels
//! leak out, so the boxes follow its surface only; a model nested inside a cavity of another
//! part of itself gets a cage for each; cages have more boxes than the paper's (README).

pub mod distance;
pub mod improve;
pub mod io;
pub mod merge;
pub mod mesh;
pub mod metrics;
pub mod obb;
pub mod provenance;
pub mod report;
pub mod tree;
pub mod union;
pub mod verify;
pub mod voxel;
pub mod wrap;

mod ffi;
#[cfg(test)]
mod testshapes;

use glam::DVec3;
use improve::{ImproveParams, ImproveReport};
use merge::{MergeParams, MergeReport, Shape, Solid};
use mesh::Mesh;
use metrics::Metrics;
use provenance::Provenance;
use serde::Serialize;
use std::time::Instant;
use thiserror::Error;
use tree::{ObbTree, TreeParams};
use verify::Verification;
use voxel::{VoxelParams, Voxels};

/// Parameters of the cage generator, one struct per stage; `Default` gives the paper's values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CageParams {
    pub voxel: VoxelParams,
    pub tree: TreeParams,
    pub merge: MergeParams,
    pub improve: ImproveParams,
    pub repair: RepairParams,
}

/// What to do when a cage fails verification.
#[derive(Debug, Clone, PartialEq)]
pub struct RepairParams {
    /// How many times to grow the boxes and redo the union before giving up. Default 3.
    pub attempts: usize,
    /// Relative growth of every box per attempt (of its enlarged size). Default 0.01.
    pub growth: f64,
}

impl Default for RepairParams {
    fn default() -> Self {
        RepairParams {
            attempts: 3,
            growth: 0.01,
        }
    }
}

/// Everything that can go wrong. Input errors are apart from internal ones.
#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Voxel(#[from] voxel::VoxelError),
    #[error(transparent)]
    Tree(#[from] tree::TreeError),
    #[error(transparent)]
    Union(#[from] union::UnionError),
    #[error(transparent)]
    Verify(#[from] verify::VerifyError),
    #[error(transparent)]
    Improve(#[from] improve::ImproveError),
    #[error(transparent)]
    Merge(#[from] merge::MergeError),
    #[error("point clouds are not supported yet: the file has vertices but no faces")]
    PointCloud,
    /// The cage failed verification after every repair attempt; the cage is kept for
    /// `--keep-failed`, never written as good.
    #[error("the cage failed verification after {attempts} repair attempts: {}", .failures.join(", "))]
    Unverified {
        attempts: usize,
        failures: Vec<String>,
        cage: Box<Cage>,
    },
}

impl Error {
    /// True when the error comes from the input or the parameters (exit code 2), not from a
    /// failure of the tool.
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Voxel(_) | Error::PointCloud => true,
            Error::Tree(e) => matches!(e, tree::TreeError::BadParam { .. }),
            Error::Union(e) => matches!(e, union::UnionError::BadSolid { .. }),
            Error::Improve(e) => matches!(e, improve::ImproveError::BadParam { .. }),
            Error::Merge(_) => true,
            Error::Verify(_) | Error::Unverified { .. } => false,
        }
    }
}

/// Wall-clock time of each stage, in seconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub voxelize: f64,
    pub tree: f64,
    pub merge: f64,
    pub union: f64,
    pub improve: f64,
    pub verify: f64,
    pub total: f64,
}

/// Facts about the run that a user may want to know.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    pub voxel_size: f64,
    pub grid: [usize; 3],
    pub feature_voxels: usize,
    pub inner_voxels: usize,
    pub tree_nodes: usize,
    /// Guards that stopped splitting, with how many nodes each stopped.
    pub guards_fired: Vec<(tree::Guard, usize)>,
    /// What registration and merging tried, kept and rejected.
    pub merge: MergeReport,
    /// What the mesh improvement did, when it ran.
    pub improve: Option<ImproveReport>,
    pub solid_parts: usize,
    pub voids_dropped: usize,
    /// Union redone after a failed verification: first without the merges, then with every
    /// solid grown a little.
    pub repairs: usize,
    /// Merged pairs in the cage as written: `merge.kept`, or 0 when a repair undid them.
    pub merged_solids: usize,
    pub initial_box_diagonal: f64,
}

/// A generated cage with its boxes and figures.
#[derive(Debug, Clone)]
pub struct Cage {
    pub mesh: Mesh,
    pub tree: ObbTree,
    /// The solids that went into the union: the tree's enlarged leaves, registered and merged
    /// where that was safe, grown by any repair.
    pub solids: Vec<Solid>,
    pub verification: Verification,
    /// Which solids each cage vertex lies on and which solid's face carries each triangle.
    pub provenance: Provenance,
    pub metrics: Metrics,
    pub timings: Timings,
    pub info: RunInfo,
}

/// Generates a verified cage for `model` (Alg. 1). A cage that fails verification is returned
/// only inside [`Error::Unverified`].
pub fn generate_cage(model: &Mesh, params: &CageParams) -> Result<Cage, Error> {
    if model.is_point_cloud() {
        return Err(Error::PointCloud);
    }
    let start = Instant::now();
    let mut timings = Timings::default();
    params.tree.validate()?;
    params.improve.validate()?;
    params.merge.validate()?;

    // Voxelize in the initial frame and form the point set P (2.1).
    let t = Instant::now();
    let voxels: Voxels = voxel::voxelize(model, &params.voxel)?;
    let vertices: Vec<DVec3> = model
        .positions()
        .iter()
        .map(|&p| DVec3::from_array(p))
        .collect();
    timings.voxelize = t.elapsed().as_secs_f64();

    // Split boxes by the improved slicing rule until the termination condition holds (2.2, 2.3).
    let t = Instant::now();
    let tree = tree::build_tree(&voxels, &vertices, &params.tree)?;
    timings.tree = t.elapsed().as_secs_f64();

    // Register and merge adjacent boxes of similar orientation and size (2.4, Alg. 2).
    let t = Instant::now();
    let (merged, merge_report) = merge::register_and_merge(&tree, &voxels, &params.merge);
    timings.merge = t.elapsed().as_secs_f64();

    // Unite the solids exactly, keep the outer shells, verify (2.4). On failure, first undo the
    // merges, then grow every solid a little, and redo.
    let mut solids = merged;
    let mut repairs = 0;
    loop {
        let t = Instant::now();
        let shapes: Vec<Shape> = solids.iter().map(|s| s.shape.clone()).collect();
        let shell = union::union_solids(&shapes)?;
        timings.union += t.elapsed().as_secs_f64();

        // Split caps, collapse needles, flip edges at high-valence vertices, each guarded (2.5).
        let t = Instant::now();
        let (mesh, improve_report) = if params.improve.enabled {
            let improved =
                improve::improve(&shell.mesh, &shell.vertex_corner_of, model, &params.improve)?;
            (improved.mesh, Some(improved.report))
        } else {
            (shell.mesh, None)
        };
        timings.improve += t.elapsed().as_secs_f64();

        let t = Instant::now();
        let verification = verify::verify(&mesh, model)?;
        timings.verify += t.elapsed().as_secs_f64();

        let passed = verification.passed();
        if !passed && repairs < params.repair.attempts {
            repairs += 1;
            if solids.iter().any(|s| s.leaves.len() > 1) {
                solids = merge::unmerged(&tree);
            } else {
                for s in &mut solids {
                    s.shape = s.shape.scaled(1.0 + params.repair.growth);
                }
            }
            continue;
        }

        // The final attempt: measure it and hand it out, as good or as failed.
        let diagonal = voxels.initial_box.diagonal();
        let metrics = metrics::measure(
            &mesh,
            model,
            tree.leaves.len(),
            &verification.vertex_distances,
            diagonal,
        );
        // Within a millionth of the diagonal: far above the outward snapping of the union (2^-24
        // of the coordinates), far below any feature of the cage.
        let provenance = provenance::provenance(&mesh, &solids, 1e-6 * diagonal);
        timings.total = start.elapsed().as_secs_f64();
        let info = RunInfo {
            voxel_size: voxels.size,
            grid: voxels.dims,
            feature_voxels: voxels.feature_count,
            inner_voxels: voxels.inner_count,
            tree_nodes: tree.nodes.len(),
            guards_fired: tree.guard_counts(),
            merge: merge_report,
            improve: improve_report,
            solid_parts: shell.solid_volumes,
            voids_dropped: shell.voids_dropped,
            repairs,
            merged_solids: solids.iter().filter(|s| s.leaves.len() > 1).count(),
            initial_box_diagonal: diagonal,
        };
        let failures = verification.failures();
        let cage = Cage {
            provenance,
            mesh,
            tree,
            solids,
            verification,
            metrics,
            timings,
            info,
        };
        return if passed {
            Ok(cage)
        } else {
            Err(Error::Unverified {
                attempts: repairs,
                failures,
                cage: Box::new(cage),
            })
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use testshapes::{boxes, cuboid};
    use tree::Outcome;

    fn params(resolution: u32) -> CageParams {
        CageParams {
            voxel: VoxelParams {
                size: voxel::VoxelSize::Resolution(resolution),
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn a_cube_gives_one_obb() {
        let cage = generate_cage(&cuboid([0.0; 3], [1.0; 3]), &params(16)).unwrap();
        assert_eq!(
            cage.tree.leaves.len(),
            1,
            "outcomes: {:?}",
            cage.tree
                .nodes
                .iter()
                .map(|n| n.outcome)
                .collect::<Vec<_>>()
        );
        assert_eq!(cage.mesh.positions().len(), 8);
        assert!(cage.verification.passed());
    }

    #[test]
    fn a_dumbbell_splits_at_its_neck() {
        // Two 2x2x2 blocks joined by a thin 2-long bar along x, neck centred at x = 3.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [2.0, 2.0, 2.0]),
            ([1.9, 0.8, 0.8], [4.1, 1.2, 1.2]),
            ([4.0, 0.0, 0.0], [6.0, 2.0, 2.0]),
        ]);
        let cage = generate_cage(&model, &params(48)).unwrap();
        let root = &cage.tree.nodes[0];
        match root.outcome {
            Outcome::SplitAtJump {
                axis: 0, position, ..
            } => {
                // The root box is centred at x = 3; the neck spans x in [2, 4].
                assert!(
                    position.abs() < 1.0,
                    "split at {position} from the centre, outside the neck"
                );
            }
            other => panic!("root was not split at a jump along its long axis: {other:?}"),
        }
        assert!(
            cage.verification.passed(),
            "{:?}",
            cage.verification.failures()
        );
    }

    #[test]
    fn an_l_splits_at_its_corner() {
        // A 6x1x1 bar along x with a 1x4x1 bar standing on its end at x in [0, 1].
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let cage = generate_cage(&model, &params(48)).unwrap();
        assert!(cage.tree.leaves.len() >= 2);
        // Some split separates the two arms: a leaf holds the foot's far end and no point of
        // the upright's top, and the boxes are tight: the cage is far smaller than the L's box.
        let ratio = cage.metrics.volume_ratio.unwrap();
        assert!(
            ratio < 2.5,
            "volume ratio {ratio}: the arms were not separated"
        );
        assert!(
            cage.verification.passed(),
            "{:?}",
            cage.verification.failures()
        );
    }

    #[test]
    fn the_same_input_gives_the_same_cage() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let a = generate_cage(&model, &params(32)).unwrap();
        let b = generate_cage(&model, &params(32)).unwrap();
        assert_eq!(a.mesh, b.mesh);
    }
}
