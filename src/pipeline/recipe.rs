//! The recipe: Alg. 1 from the voxels to a verified cage, one stage call per line ([`cage`]),
//! and the timed calls of the stages it reads ([`Stages`]).

use super::backend::{Backends, ModelView};
use super::repair::{self, Repaired};
use super::report::Budget;
use super::voxelized::Grid;
use super::{timed, Cage, CageParams, Control, RunInfo, Timings};
use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::handles::{self, Filler, HandleReport};
use crate::stages::improve::{ImproveError, ImproveParams, ImproveReport};
use crate::stages::merge::{self, MergeReport, Solid};
use crate::stages::metrics::{self, Metrics};
use crate::stages::model::ModelContext;
use crate::stages::provenance::{self, Provenance};
use crate::stages::tree::{ObbTree, Refinement};
use crate::stages::union::Shell;
use crate::stages::verify::{self, Verification};
use std::borrow::Cow;
use std::time::Instant;

/// Alg. 1 from the voxels on: the tree, its refinement, the merge, the handles, the union, the
/// improvement and verification with their repairs, the metrics and the provenance. A cage
/// that fails verification is returned only inside [`Error::Unverified`].
pub(super) fn cage(mut s: Stages, from: Start) -> Result<Cage, Error> {
    // 2.2, 2.3: split boxes by the slicing rule until the termination condition holds.
    let tree = s.tree(from)?;
    // 3.4, Fig. 18: slice the chosen leaves further, when any are chosen.
    let (tree, refinement) = s.refine(from, tree)?;
    // The model's surface, probes and volume, for every later stage: built beside the next
    // three on a second thread, when there is one ([`Stages::beside`]).
    let (model, united) = s.beside(|s| {
        // 2.4, Alg. 2: register and merge adjacent boxes of similar orientation and size.
        let (solids, merged) = s.merge(&tree)?;
        // Ours: fill the tunnels the union of the boxes has beyond the model's genus.
        let (solids, filled) = s.fill_handles(&tree, solids)?;
        // 2.4: unite the solids exactly and keep the outer shell of each solid part.
        let shell = s.union(&solids)?;
        Ok::<_, Error>((solids, merged, filled, shell))
    });
    let (model, (solids, merged, filled, shell)) = (model?, united?);
    // 2.5, ours: improve and verify; on failure undo the merges, then grow, and again.
    let cage = repair::until_verified(&mut s, &model, &tree, solids, shell)?;
    // Table 1's figures (4) and ours, on the cage handed out.
    let metrics = s.measure(&model, &cage, &tree);
    // Ours: which solid made each vertex and face.
    let provenance = s.provenance(&cage);
    // The facts of the run, from each stage's report.
    let info = s.info(&tree, refinement, merged, filled, &cage);
    s.handed_out(cage, tree, provenance, metrics, info)
        .checked()
}

/// Where a cage's tree comes from.
#[derive(Debug, Clone, Copy)]
pub(super) enum Start<'a> {
    /// Built from the grid (2.2, 2.3), then refined where `params.refine` chooses.
    Build,
    /// A cluster's tree, built before in `seconds` (and kept while other clusters are merged),
    /// refined where `params.refine` chooses.
    Built(&'a ObbTree, f64),
    /// A cage's tree, refined by `params.refine` ([`super::Voxelized::refine`]).
    Refine(&'a ObbTree),
}

/// When a run began, and the time of the voxelization it counts.
#[derive(Debug, Clone, Copy)]
pub(super) struct Clock {
    /// The voxelization's wall-clock time, in seconds: `timings.voxelize`, in `timings.total`.
    pub(super) voxelized: f64,
    /// When the stages after the voxelization began.
    pub(super) start: Instant,
}

/// One cage's stages, each timed into `timings`: the grid and the mesh it was made from (the
/// whole model, or a cluster of its parts), the parameters, and the union and improvement.
pub(super) struct Stages<'a> {
    pub(super) grid: &'a Grid,
    pub(super) model: &'a Mesh,
    pub(super) params: &'a CageParams,
    pub(super) backends: &'a Backends,
    pub(super) clock: Clock,
    pub(super) timings: Timings,
    /// Diagonal of the grid's initial box, in model units.
    pub(super) diagonal: f64,
}

impl<'a> Stages<'a> {
    /// The stages of a cage of `model`, the mesh `grid` was made from.
    pub(super) fn new(
        grid: &'a Grid,
        model: &'a Mesh,
        params: &'a CageParams,
        backends: &'a Backends,
        clock: Clock,
    ) -> Stages<'a> {
        Stages {
            grid,
            model,
            params,
            backends,
            clock,
            timings: Timings {
                voxelize: clock.voxelized,
                ..Timings::default()
            },
            diagonal: grid.voxels.initial_box.diagonal(),
        }
    }

    /// The OBB tree (2.2, 2.3): built, or the one given.
    fn tree<'t>(&mut self, from: Start<'t>) -> Result<Cow<'t, ObbTree>, Error> {
        match from {
            Start::Build => {
                let (grid, params) = (self.grid, self.params);
                let tree = self
                    .control()
                    .stage("tree", &mut self.timings.tree, || grid.tree(params))??;
                Ok(Cow::Owned(tree))
            }
            Start::Built(tree, seconds) => {
                self.timings.tree = seconds;
                Ok(Cow::Borrowed(tree))
            }
            Start::Refine(tree) => Ok(Cow::Borrowed(tree)),
        }
    }

    /// `tree` with the leaves `params.refine` chooses sliced further (3.4, Fig. 18), when it
    /// chooses any or the run is a refinement.
    fn refine(
        &mut self,
        from: Start,
        tree: Cow<ObbTree>,
    ) -> Result<(ObbTree, Option<Refinement>), Error> {
        let refine = &self.params.refine;
        if refine.is_empty() && !matches!(from, Start::Refine(_)) {
            return Ok((tree.into_owned(), None));
        }
        let (grid, params) = (self.grid, self.params);
        let (tree, refinement) =
            self.control()
                .stage("refine", &mut self.timings.refine, || {
                    grid.refine(&tree, refine, params)
                })??;
        Ok((tree, Some(refinement)))
    }

    /// Runs `stages` while the model's context is built on a second thread (with
    /// `execution.threads` 2 or more and a thread to be had; else it is built here after them).
    /// The union's own second thread shares the cores with it. The first stage that uses the
    /// context, the improvement or else the verification, is timed with the wait for it.
    fn beside<T>(
        &mut self,
        stages: impl FnOnce(&mut Self) -> T,
    ) -> (Result<ModelContext<'a>, Error>, T) {
        let (model, genus, diagonal) = (self.model, self.grid.model_genus, self.diagonal);
        let threads = self.params.execution.threads;
        let gaps = &self.params.verify.gaps;
        let cancel = self.params.execution.control.cancel.as_ref();
        let build = move || ModelContext::new(model, genus, diagonal, threads, Some(gaps), cancel);
        std::thread::scope(|scope| {
            let building = (threads >= 2)
                .then(|| std::thread::Builder::new().spawn_scoped(scope, build).ok())
                .flatten();
            let out = stages(self);
            let t = &mut self.timings;
            let first_user = if self.params.improve.enabled {
                &mut t.improve
            } else {
                &mut t.verify
            };
            let context = timed(first_user, || match building {
                Some(b) => b.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                None => build(),
            });
            (context.map_err(Error::from), out)
        })
    }

    /// The run's cancel token and progress sink.
    fn control(&self) -> &'a Control {
        &self.params.execution.control
    }

    /// Registration and merging of adjacent boxes (2.4, Alg. 2).
    fn merge(&mut self, tree: &ObbTree) -> Result<(Vec<Solid>, MergeReport), Error> {
        let (voxels, params) = (&self.grid.voxels, &self.params.merge);
        self.control().stage("merge", &mut self.timings.merge, || {
            merge::register_and_merge(tree, voxels, params)
        })
    }

    /// `solids` with fillers of the tunnels the union of the boxes has beyond the model's
    /// genus (ours).
    fn fill_handles(
        &mut self,
        tree: &ObbTree,
        mut solids: Vec<Solid>,
    ) -> Result<(Vec<Solid>, HandleReport), Error> {
        let allowed = self.grid.model_genus.unwrap_or(0);
        let (voxel, params) = (self.grid.voxels.size, &self.params.handles);
        let (fillers, report) =
            self.control()
                .stage("handles", &mut self.timings.handles, || {
                    handles::fill_handles(&tree.boxes, allowed, voxel, params)
                })?;
        solids.extend(filler_solids(&fillers, tree));
        Ok((solids, report))
    }

    /// The union of `solids`, with the outer shell of each solid part (2.4): exact, by
    /// default ([`super::CgalUnion`]).
    pub(super) fn union(&mut self, solids: &[Solid]) -> Result<Shell, Error> {
        let (union, execution) = (&self.backends.union, &self.params.execution);
        let control = self.control();
        let shell = control.stage("union", &mut self.timings.union, || {
            union.unite(&merge::shapes(solids), execution)
        })?;
        // A union that failed once the run was cancelled failed for that (it checks the token).
        match shell {
            Err(_) if control.check().is_err() => Err(Error::Cancelled),
            shell => Ok(shell?),
        }
    }

    /// The improvement of the union's shell (2.5), or the shell as it is when it is off. The
    /// tightening never takes a vertex nearer than the clearance the verification asks for; a
    /// slab is not tightened.
    pub(super) fn improve(
        &mut self,
        model: &ModelContext,
        shell: &Shell,
    ) -> Result<(Mesh, Option<ImproveReport>), Error> {
        let params = self.params;
        if !params.improve.enabled {
            return Ok((shell.mesh.clone(), None));
        }
        let improve_params: ImproveParams = params
            .improve
            .kept_clear(params.verify.min_clearance_model_units, model.diagonal);
        // A slab keeps the room its grid gave it on both sides (`ImproveParams::for_slab`).
        let improve_params = if self.grid.voxels.slab {
            improve_params.for_slab()
        } else {
            improve_params
        };
        let (improvement, execution) = (&self.backends.improvement, &params.execution);
        let control = self.control();
        control.check()?;
        let improved = timed(&mut self.timings.improve, || {
            improvement.improve(shell, &ModelView::new(model), &improve_params, execution)
        });
        control.report("improve", 1.0);
        match improved {
            Err(ImproveError::Cancelled) => Err(Error::Cancelled),
            other => Ok(other?),
        }
    }

    /// The exact checks of `cage` (ours).
    pub(super) fn verify(
        &mut self,
        model: &ModelContext,
        cage: &Mesh,
    ) -> Result<Verification, Error> {
        let params = &self.params.verify;
        Ok(self
            .control()
            .stage("verify", &mut self.timings.verify, || {
                verify::verify_in(cage, model, params)
            })??)
    }

    /// Table 1's figures (4) and ours.
    fn measure(&mut self, model: &ModelContext, cage: &Repaired, tree: &ObbTree) -> Metrics {
        let hausdorff = self.params.verify.hausdorff;
        timed(&mut self.timings.verify, || {
            let distances = &cage.verification.vertex_distances;
            metrics::measure_in(&cage.mesh, model, tree.leaves.len(), distances, hausdorff)
        })
    }

    /// Which solid made each vertex and face, within a millionth of the diagonal: far above
    /// the outward snapping of the union (2^-24 of the coordinates), far below any feature.
    fn provenance(&self, cage: &Repaired) -> Provenance {
        provenance::provenance(&cage.mesh, &cage.solids, 1e-6 * self.diagonal)
    }

    /// The facts of the run, from the grid, the tree and each stage's report.
    fn info(
        &self,
        tree: &ObbTree,
        refinement: Option<Refinement>,
        merge: MergeReport,
        handles: HandleReport,
        cage: &Repaired,
    ) -> RunInfo {
        let voxels = &self.grid.voxels;
        RunInfo {
            voxel_size: voxels.size,
            voxel_size_coarsened_from: voxels.coarsened_from,
            grid: voxels.dims,
            feature_voxels: voxels.feature_count,
            inner_voxels: voxels.inner_count,
            holes: voxels.holes.clone(),
            tree_nodes: tree.nodes.len(),
            guards_fired: tree.guard_counts(),
            refinement,
            merge,
            handles,
            improve: cage.improve.clone(),
            solid_parts: cage.solid_parts,
            voids_dropped: cage.voids_dropped,
            repairs: cage.repairs,
            merged_solids: cage.solids.iter().filter(|s| s.leaves.len() > 1).count(),
            initial_box_diagonal: self.diagonal,
            parts: None,
            budget: Budget::of(
                self.params.improve.max_vertices,
                cage.mesh.positions().len(),
            ),
        }
    }

    /// The cage handed out, with its time per stage.
    fn handed_out(
        self,
        cage: Repaired,
        tree: ObbTree,
        provenance: Provenance,
        metrics: Metrics,
        info: RunInfo,
    ) -> Cage {
        let mut timings = self.timings;
        timings.total = self.clock.voxelized + self.clock.start.elapsed().as_secs_f64();
        Cage {
            mesh: cage.mesh,
            tree,
            solids: cage.solids,
            verification: cage.verification,
            provenance,
            metrics,
            timings,
            info,
        }
    }
}

/// The fillers as solids of the union, each with the leaves of its ring.
fn filler_solids(fillers: &[Filler], tree: &ObbTree) -> Vec<Solid> {
    fillers
        .iter()
        .flat_map(|f| {
            let ring: Vec<usize> = f
                .ring
                .iter()
                .filter_map(|&i| tree.leaves.get(i).copied())
                .collect();
            f.boxes.iter().map(move |&b| Solid {
                shape: merge::Shape::Box(b),
                leaves: Vec::new(),
                fills: ring.clone(),
            })
        })
        .collect()
}
