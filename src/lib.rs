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
//! [`generate_cage`] runs it all; [`Voxelized`] keeps stage 1 to make several cages from one
//! voxelization, and [`generate_levels`] uses it for hierarchical cages (3.5, Fig. 12).
//!
//! Beside the pipeline: [`preview`] draws a finished cage, its solids and the model into one
//! PNG, on the CPU; [`distance`], the sampled two-sided Hausdorff distance between two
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
pub mod paper;
pub mod preview;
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
use verify::{Verification, VerifyParams};
use voxel::{VoxelParams, Voxels};

/// Parameters of the cage generator, one struct per stage; `Default` gives the paper's values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CageParams {
    pub voxel: VoxelParams,
    pub tree: TreeParams,
    pub merge: MergeParams,
    pub improve: ImproveParams,
    pub repair: RepairParams,
    pub verify: VerifyParams,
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
    /// [`Voxelized::cage`] was given other voxel parameters than the voxelization's.
    #[error("the voxel parameters differ from those the model was voxelized with; voxelize it again with them")]
    VoxelParamsMismatch,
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
            Error::Voxel(_) | Error::PointCloud | Error::VoxelParamsMismatch => true,
            Error::Tree(e) => matches!(e, tree::TreeError::BadParam { .. }),
            Error::Union(e) => matches!(e, union::UnionError::BadSolid { .. }),
            Error::Improve(e) => matches!(
                e,
                improve::ImproveError::BadParam { .. } | improve::ImproveError::Conflict(_)
            ),
            Error::Merge(_) => true,
            Error::Verify(e) => matches!(e, verify::VerifyError::BadClearance(_)),
            Error::Unverified { .. } => false,
        }
    }
}

/// Wall-clock time of each stage, in seconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    /// The voxelization this cage was made from. Cages made from one [`Voxelized`] (the levels
    /// of [`generate_levels`]) all report the same shared time, and each `total` includes it:
    /// count it once when summing over levels.
    pub voxelize: f64,
    pub tree: f64,
    pub merge: f64,
    pub union: f64,
    pub improve: f64,
    /// The exact checks, and the measuring of the cage that is handed out.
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

impl CageParams {
    /// Checks every stage's parameters, before any work is done.
    pub fn validate(&self) -> Result<(), Error> {
        self.tree.validate()?;
        self.improve.validate()?;
        self.merge.validate()?;
        self.verify.validate()?;
        Ok(())
    }

    /// These parameters with the termination thresholds of one level of a hierarchy (3.5).
    pub fn with_level(&self, (eta, varsigma): (f64, f64)) -> CageParams {
        let mut params = self.clone();
        params.tree.eta = eta;
        params.tree.varsigma = varsigma;
        params
    }
}

/// A model voxelized once, with its point set P (2.1), ready to give any number of cages
/// (hierarchical cages, 3.5, Fig. 12): each [`Voxelized::cage`] builds its own tree, merges,
/// unites, improves and verifies, and none voxelizes again. [`generate_cage`] is the one-call
/// shortcut.
#[derive(Debug, Clone)]
pub struct Voxelized<'m> {
    model: &'m Mesh,
    params: VoxelParams,
    voxels: Voxels,
    /// The mesh vertices, the part of P the tree takes apart from the inner voxels.
    vertices: Vec<DVec3>,
    seconds: f64,
}

impl<'m> Voxelized<'m> {
    /// Voxelizes `model` in its initial frame and forms the point set P (2.1).
    pub fn new(model: &'m Mesh, params: &VoxelParams) -> Result<Voxelized<'m>, Error> {
        if model.is_point_cloud() {
            return Err(Error::PointCloud);
        }
        let t = Instant::now();
        let voxels = voxel::voxelize(model, params)?;
        let vertices = model
            .positions()
            .iter()
            .map(|&p| DVec3::from_array(p))
            .collect();
        Ok(Voxelized {
            model,
            params: params.clone(),
            voxels,
            vertices,
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The voxel grid.
    pub fn voxels(&self) -> &Voxels {
        &self.voxels
    }

    /// Wall-clock time of the voxelization, in seconds: the `voxelize` time of every cage made
    /// from it.
    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Generates a verified cage from this voxelization (Alg. 1 from 2.2 on). `params.voxel`
    /// must be the voxel parameters this was made with ([`Error::VoxelParamsMismatch`]
    /// otherwise). A cage that fails verification is returned only inside
    /// [`Error::Unverified`].
    pub fn cage(&self, params: &CageParams) -> Result<Cage, Error> {
        let start = Instant::now();
        if params.voxel != self.params {
            return Err(Error::VoxelParamsMismatch);
        }
        params.validate()?;
        let (model, voxels) = (self.model, &self.voxels);
        let mut timings = Timings {
            voxelize: self.seconds,
            ..Timings::default()
        };

        // Split boxes by the improved slicing rule until the termination condition holds (2.2, 2.3).
        let t = Instant::now();
        let tree = tree::build_tree(voxels, &self.vertices, &params.tree)?;
        timings.tree = t.elapsed().as_secs_f64();

        // Register and merge adjacent boxes of similar orientation and size (2.4, Alg. 2).
        let t = Instant::now();
        let (merged, merge_report) = merge::register_and_merge(&tree, voxels, &params.merge);
        timings.merge = t.elapsed().as_secs_f64();

        // Unite the solids exactly, keep the outer shells, verify (2.4). On failure, first undo the
        // merges, then grow every solid a little, and redo.
        let mut solids = merged;
        let diagonal = voxels.initial_box.diagonal();
        let mut repairs = 0;
        loop {
            let t = Instant::now();
            let shapes: Vec<Shape> = solids.iter().map(|s| s.shape.clone()).collect();
            let shell = union::union_solids(&shapes)?;
            timings.union += t.elapsed().as_secs_f64();

            // Split caps, collapse needles, flip edges at high-valence vertices, each guarded (2.5).
            let t = Instant::now();
            let (mesh, improve_report) = if params.improve.enabled {
                // The tightening never takes a vertex nearer than the clearance the
                // verification asks for (a hair farther, so that rounding in the distances
                // cannot put a vertex moved to the floor under it).
                let clearance = params.verify.min_clearance * (1.0 + 1e-9) / diagonal;
                let mut improve_params = params.improve.clone();
                if clearance < 1.0 {
                    improve_params.tighten_gap = improve_params.tighten_gap.max(clearance);
                }
                let improved = improve::improve(
                    &shell.mesh,
                    &shell.vertex_corner_of,
                    model,
                    &improve_params,
                    diagonal,
                )?;
                (improved.mesh, Some(improved.report))
            } else {
                (shell.mesh, None)
            };
            timings.improve += t.elapsed().as_secs_f64();

            let t = Instant::now();
            let verification = verify::verify_with(&mesh, model, &params.verify)?;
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
            let t = Instant::now();
            let metrics = metrics::measure(
                &mesh,
                model,
                tree.leaves.len(),
                &verification.vertex_distances,
                diagonal,
                params.verify.hausdorff,
            );
            timings.verify += t.elapsed().as_secs_f64();
            // Within a millionth of the diagonal: far above the outward snapping of the union (2^-24
            // of the coordinates), far below any feature of the cage.
            let provenance = provenance::provenance(&mesh, &solids, 1e-6 * diagonal);
            timings.total = self.seconds + start.elapsed().as_secs_f64();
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
}

/// Generates a verified cage for `model` (Alg. 1): voxelizes, then [`Voxelized::cage`]. A cage
/// that fails verification is returned only inside [`Error::Unverified`].
pub fn generate_cage(model: &Mesh, params: &CageParams) -> Result<Cage, Error> {
    if model.is_point_cloud() {
        return Err(Error::PointCloud);
    }
    params.validate()?;
    // Voxelize in the initial frame and form the point set P (2.1), then the rest of Alg. 1.
    Voxelized::new(model, &params.voxel)?.cage(params)
}

/// Hierarchical cages (3.5, Fig. 12): one cage per level, all from one voxelization.
#[derive(Debug)]
pub struct Levels<'m> {
    /// The one voxelization every level was made from.
    pub voxelized: Voxelized<'m>,
    /// One result per level, in the order given: a verified cage, or why the level has none.
    pub cages: Vec<Result<Cage, Error>>,
}

/// Generates one cage per `(eta, varsigma)` level (3.5, Fig. 12), voxelizing once; every other
/// parameter comes from `params`. Every level's parameters are checked before any work, so a
/// bad level fails the whole call. Each level's cage is the one [`generate_cage`] gives with
/// that level's thresholds, and its `timings.voxelize` is the shared voxelization's time (in
/// every level, so count it once when summing over levels).
pub fn generate_levels<'m>(
    model: &'m Mesh,
    params: &CageParams,
    levels: &[(f64, f64)],
) -> Result<Levels<'m>, Error> {
    if model.is_point_cloud() {
        return Err(Error::PointCloud);
    }
    let per_level: Vec<CageParams> = levels.iter().map(|&l| params.with_level(l)).collect();
    for p in &per_level {
        p.validate()?;
    }
    let voxelized = Voxelized::new(model, &params.voxel)?;
    let cages = per_level.iter().map(|p| voxelized.cage(p)).collect();
    Ok(Levels { voxelized, cages })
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

    #[test]
    fn levels_share_one_voxelization_and_match_single_runs() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let levels = [(0.75, 0.3), (0.8, 0.6)];
        let run = generate_levels(&model, &params(32), &levels).unwrap();
        assert_eq!(run.cages.len(), 2);
        for (level, result) in levels.iter().zip(&run.cages) {
            let cage = result.as_ref().unwrap();
            // Every level reports the one voxelization: its very time and grid.
            assert_eq!(
                cage.timings.voxelize.to_bits(),
                run.voxelized.seconds().to_bits(),
                "level {level:?}: voxelize time"
            );
            assert_eq!(cage.info.grid, run.voxelized.voxels().dims);
            assert_eq!(cage.info.inner_voxels, run.voxelized.voxels().inner_count);
            let single = generate_cage(&model, &params(32).with_level(*level)).unwrap();
            assert_eq!(
                io::encode_mesh(&cage.mesh, io::Format::Obj),
                io::encode_mesh(&single.mesh, io::Format::Obj),
                "level {level:?}: the cage differs from generate_cage's"
            );
        }
    }

    #[test]
    fn a_bad_level_fails_the_whole_call() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        for level in [(1.5, 0.3), (0.75, 0.0), (f64::NAN, 0.5)] {
            match generate_levels(&model, &params(16), &[(0.75, 0.5), level]) {
                Err(e) => assert!(e.is_input_error(), "{level:?}: {e}"),
                Ok(_) => panic!("{level:?} was accepted"),
            }
        }
    }

    #[test]
    fn other_voxel_params_are_refused() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let voxelized = Voxelized::new(&model, &params(16).voxel).unwrap();
        assert!(matches!(
            voxelized.cage(&params(24)),
            Err(Error::VoxelParamsMismatch)
        ));
    }
}
