//! The pipeline of Alg. 1, stage by stage: [`generate_cage`] (one cage), [`Voxelized`] (a model
//! voxelized once, for several cages) and [`generate_levels`] (hierarchical cages, 3.5).
//!
//! `recipe::cage` is the recipe: one stage call per line, each timed. The stages are in
//! [`crate::stages`]; this module only orders them, keeps their reports and repairs a cage that
//! fails verification.
//!
//! | file | what |
//! |---|---|
//! | `params.rs` | [`CageParams`], one struct per stage, and the [`Profile`]s |
//! | `control.rs` | [`Cancel`] and [`Progress`]: stopping and watching a run from outside |
//! | `voxelized.rs` | [`Voxelized`]: the model voxelized once, on one grid or one per cluster |
//! | `recipe.rs` | the recipe, from the voxels to a verified cage, and its timed stage calls |
//! | `backend.rs` | the union and the improvement as traits, CGAL's the defaults: [`Backends`] |
//! | `repair.rs` | improve and verify until verified: undo the merges, then grow the solids |
//! | `report.rs` | [`Cage`], [`RunInfo`], [`Timings`] and how they add up over clusters |
//! | `levels.rs` | [`generate_levels`]: hierarchical cages (3.5) from one voxelization |
//! | `clusters/` | a model whose parts lie far apart: one grid and cage per cluster, joined |

use crate::error::Error;
use crate::mesh::Mesh;
use std::time::Instant;

mod backend;
mod clusters;
mod control;
mod levels;
mod params;
mod recipe;
mod repair;
mod report;
mod voxelized;

pub use backend::{
    generate_cage_with, Backends, CgalImprovement, CgalUnion, Improvement, ModelView, Union,
};
pub use control::{Cancel, Control, Progress};
pub use levels::{generate_levels, Levels};
pub use params::{CageParams, Execution, Profile, RepairParams};
pub use report::{Budget, BudgetMissed, Cage, ClusterInfo, PartsInfo, RunInfo, Timings};
pub use voxelized::Voxelized;

/// Runs `stage` and adds its wall-clock time to `slot`.
fn timed<T>(slot: &mut f64, stage: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = stage();
    *slot += t.elapsed().as_secs_f64();
    out
}

/// Generates a verified cage for `model` (Alg. 1): voxelizes, then [`Voxelized::cage`]. A cage
/// that fails verification is returned only inside [`Error::Unverified`].
pub fn generate_cage(model: &Mesh, params: &CageParams) -> Result<Cage, Error> {
    params.validate()?;
    // 2.1: voxelize in the initial frame and form the point set P; then the rest of Alg. 1.
    voxelize(model, params)?.cage(params)
}

/// The voxelization of `model` for a run of `params`, watched by its control (the time is the
/// [`Voxelized`]'s own).
fn voxelize<'m>(model: &'m Mesh, params: &CageParams) -> Result<Voxelized<'m>, Error> {
    let mut seconds = 0.0;
    params
        .execution
        .control
        .stage("voxelize", &mut seconds, || {
            Voxelized::new_on(model, &params.voxel, params.execution.threads)
        })?
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io;
    use crate::stages::tree::{self, RefineParams};
    use crate::stages::voxel::{self, VoxelParams};
    use crate::testshapes::{boxes, cuboid};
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
    fn a_frame_of_four_separate_bars_gets_a_cage_without_its_hole() {
        // Four closed bars overlapping at the corners of a square: each is genus 0, so the
        // frame's hole is a handle the model's surfaces do not have, and the cage spans it.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 5.0, 0.0], [6.0, 6.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 6.0, 1.0]),
            ([5.0, 0.0, 0.0], [6.0, 6.0, 1.0]),
        ]);
        let cage = generate_cage(&model, &params(48)).unwrap();
        assert_eq!(cage.metrics.model_genus, Some(0));
        assert_eq!(cage.metrics.cage_genus, 0, "{:?}", cage.info.handles);
        assert!(cage.info.handles.fillers >= 1, "{:?}", cage.info.handles);
        assert!(cage
            .solids
            .iter()
            .any(|s| s.leaves.is_empty() && !s.fills.is_empty()));
        // Kept, the hole stays: the boxes follow the bars around it.
        let mut keep = params(48);
        keep.handles.enabled = false;
        let holed = generate_cage(&model, &keep).unwrap();
        assert_eq!(holed.metrics.cage_genus, 1, "{:?}", holed.info.handles);
        assert!(holed.verification.passed() && cage.verification.passed());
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
    fn the_paper_profile_runs_none_of_our_steps() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let paper = CageParams::paper();
        assert_eq!(paper.profile, Profile::Paper);
        assert_eq!(CageParams::ours(), CageParams::default());
        let cage = generate_cage(&model, &paper).unwrap();
        let report = cage
            .info
            .improve
            .as_ref()
            .expect("the paper improves the mesh");
        assert_eq!(report.moves, 0, "the tightening is ours");
        assert!(cage.verification.passed());
        // The paper's voxel size: the minimum distance between two vertices of the L (1).
        assert_eq!(cage.info.voxel_size, 1.0);
    }

    #[test]
    fn refining_a_cage_keeps_its_other_boxes_and_matches_the_params_route() {
        // Fig. 18 on the L: one leaf sliced further, from a cage's tree and from the params.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let voxelized = Voxelized::new(&model, &params(32).voxel).unwrap();
        let before = voxelized.cage(&params(32)).unwrap();
        let target = before.tree.leaves[0];
        let mut refined_params = params(32);
        refined_params.refine = RefineParams {
            leaves: vec![target],
            ..Default::default()
        };
        let after = voxelized.refine(&before.tree, &refined_params).unwrap();
        assert!(
            after.verification.passed(),
            "{:?}",
            after.verification.failures()
        );
        assert_eq!(after.metrics.obbs, before.metrics.obbs + 1);
        let refinement = after.info.refinement.as_ref().expect("a refinement report");
        assert_eq!(refinement.refined[0].id, target);
        for (i, &id) in before.tree.leaves.iter().enumerate().skip(1) {
            let j = after.tree.leaves.iter().position(|&l| l == id).unwrap();
            assert_eq!(
                format!("{:?}", before.tree.boxes[i]),
                format!("{:?}", after.tree.boxes[j]),
                "leaf {id}: its box changed"
            );
        }
        // The same refinement asked for in the parameters gives the same cage.
        let direct = generate_cage(&model, &refined_params).unwrap();
        assert_eq!(
            io::encode_mesh(&direct.mesh, io::Format::Obj),
            io::encode_mesh(&after.mesh, io::Format::Obj)
        );
        // An id that is no leaf is the input's fault, and says which ids are.
        let mut unknown = refined_params.clone();
        unknown.refine.leaves = vec![0];
        match voxelized.refine(&before.tree, &unknown) {
            Err(e) => {
                assert!(e.is_input_error(), "{e}");
                assert!(e.to_string().contains(&target.to_string()), "{e}");
            }
            Ok(_) => panic!("the root was refined as a leaf"),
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

    #[test]
    fn a_cancelled_run_stops_and_the_progress_hears_every_stage() {
        use std::sync::{Arc, Mutex};
        let model = cuboid([0.0; 3], [1.0, 2.0, 3.0]);
        let heard = Arc::new(Mutex::new(Vec::<(String, f64)>::new()));
        let mut p = params(16);
        let sink = heard.clone();
        p.execution.control.progress = Some(Arc::new(move |stage: &str, fraction: f64| {
            sink.lock().unwrap().push((stage.to_string(), fraction));
        }));
        let watched = generate_cage(&model, &p).unwrap();
        let heard = heard.lock().unwrap().clone();
        let begun: Vec<&str> = heard
            .iter()
            .filter(|(_, f)| *f == 0.0)
            .map(|(s, _)| s.as_str())
            .collect();
        assert_eq!(
            begun,
            ["voxelize", "tree", "merge", "handles", "union", "improve", "verify"]
        );
        assert!(heard.iter().all(|(_, f)| (0.0..=1.0).contains(f)));
        assert_eq!(heard.last().unwrap(), &("verify".to_string(), 1.0));
        // The same cage as a run nobody watches.
        assert_eq!(
            watched.mesh,
            generate_cage(&model, &params(16)).unwrap().mesh
        );

        // Cancelled in the middle: by the sink itself, when the union begins.
        let cancel = Cancel::new();
        let mut p = params(16);
        let token = cancel.clone();
        p.execution.control.cancel = Some(cancel.clone());
        p.execution.control.progress = Some(Arc::new(move |stage: &str, _| {
            if stage == "union" {
                token.cancel();
            }
        }));
        assert!(matches!(generate_cage(&model, &p), Err(Error::Cancelled)));
        assert!(cancel.is_cancelled());
        assert!(!Error::Cancelled.is_input_error());
    }
}
