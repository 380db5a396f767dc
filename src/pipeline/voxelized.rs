//! A model voxelized once ([`Voxelized`]): on one grid, or on one grid per cluster of its parts.

use super::backend::Backends;
use super::recipe::{self, Clock, Stages, Start};
use super::{clusters, Cage, CageParams};
use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::tree::{self, ObbTree, RefineParams, Refinement};
use crate::stages::voxel::parts::{self, Cluster, Parts};
use crate::stages::voxel::{self, VoxelParams, Voxels};
use glam::DVec3;
use std::sync::Arc;
use std::time::Instant;

/// A model voxelized once, with its point set P (2.1), ready to give any number of cages
/// (hierarchical cages, 3.5, Fig. 12): each [`Voxelized::cage`] builds its own tree, merges,
/// unites, improves and verifies, and none voxelizes again.
/// [`generate_cage`](super::generate_cage) is the one-call shortcut.
///
/// A model whose parts lie far apart ([`VoxelParams::parts`]) is voxelized on one grid per
/// cluster of parts; each cage then runs the pipeline on every cluster and joins the cages
/// (see [`Voxelized::cage`]).
#[derive(Debug, Clone)]
pub struct Voxelized<'m> {
    model: &'m Mesh,
    params: VoxelParams,
    grids: Grids,
    /// Connected parts of the model.
    parts: usize,
    /// Why the clusters of parts were merged into the one grid, when they were.
    merged: Vec<String>,
    seconds: f64,
}

/// The grid of the whole model, or one per cluster of its parts.
#[derive(Debug, Clone)]
#[allow(
    clippy::large_enum_variant,
    reason = "one per voxelization, moved rarely: a box would only add an indirection"
)]
enum Grids {
    One(Grid),
    Clusters(Vec<Arc<ClusterGrid>>, clusters::ClusterVoxels),
}

/// One voxel grid with the rest of the point set P: what the stages after the voxelization
/// need, with the model (or the cluster of its parts) it was made from kept apart.
#[derive(Debug, Clone)]
pub(crate) struct Grid {
    pub(super) voxels: Voxels,
    /// The mesh vertices, the part of P the tree takes apart from the inner voxels.
    vertices: Vec<DVec3>,
    /// The model's genus ([`Mesh::genus`]; `None` for a point cloud, whose cage may have no
    /// handle).
    pub(super) model_genus: Option<usize>,
    seconds: f64,
}

/// A cluster of the model's parts with a grid of its own.
#[derive(Debug, Clone)]
pub(crate) struct ClusterGrid {
    /// Which parts, vertices and triangles of the model.
    pub(crate) cluster: Cluster,
    /// The cluster as a mesh of its own ([`Cluster::mesh`]).
    pub(crate) mesh: Mesh,
    pub(crate) grid: Grid,
    /// Why clusters were merged into this one, in order; empty for a cluster as found.
    pub(crate) merged: Vec<String>,
}

impl<'m> Voxelized<'m> {
    /// Voxelizes `model` in its initial frame and forms the point set P (2.1): on one grid,
    /// or on one grid per cluster of its parts ([`VoxelParams::parts`]). A cluster that
    /// cannot be voxelized on its own (a flat part, say) is merged with the nearest cluster.
    pub fn new(model: &'m Mesh, params: &VoxelParams) -> Result<Voxelized<'m>, Error> {
        Voxelized::new_on(model, params, 1)
    }

    /// As [`Voxelized::new`], with `threads` ([`crate::Execution::threads`]): with 2 or more,
    /// a single grid's voxelization marks the cells on the cores and the model's genus is
    /// found beside it (the same grid with any count).
    pub(crate) fn new_on(
        model: &'m Mesh,
        params: &VoxelParams,
        threads: u32,
    ) -> Result<Voxelized<'m>, Error> {
        let t = Instant::now();
        params.parts.validate()?;
        let clusters = match params.parts {
            Parts::Clusters { gap, .. } if !model.is_point_cloud() => parts::clusters(model, gap),
            _ => Vec::new(),
        };
        let parts = match clusters.len() {
            _ if model.is_point_cloud() => 1,
            0 => parts::parts(model).len().max(1),
            _ => clusters.iter().map(|c| c.parts.len()).sum::<usize>().max(1),
        };
        let mut merged = Vec::new();
        let grids = if clusters.len() > 1 {
            let todo: Vec<(Cluster, Vec<String>)> =
                clusters.into_iter().map(|c| (c, Vec::new())).collect();
            let voxels = clusters::ClusterVoxels::new(model, &todo, params);
            let mut grids = clusters::voxelize(model, Vec::new(), todo, &voxels)?;
            if grids.len() == 1 {
                // Every cluster was merged into one: the whole model, on one grid.
                let one = Arc::unwrap_or_clone(grids.pop().expect("one grid"));
                merged = one.merged;
                Grids::One(one.grid)
            } else {
                Grids::Clusters(grids, voxels)
            }
        } else {
            Grids::One(Grid::new(model, params, threads)?)
        };
        Ok(Voxelized {
            model,
            params: params.clone(),
            grids,
            parts,
            merged,
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The voxel grid: the only one, or the first cluster's when there are several (see
    /// [`Voxelized::grids`]).
    pub fn voxels(&self) -> &Voxels {
        self.grids()[0]
    }

    /// Every voxel grid: one, or one per cluster of parts in the order of their cages.
    pub fn grids(&self) -> Vec<&Voxels> {
        match &self.grids {
            Grids::One(g) => vec![&g.voxels],
            Grids::Clusters(c, _) => c.iter().map(|c| &c.grid.voxels).collect(),
        }
    }

    /// Wall-clock time of the voxelization, in seconds: the `voxelize` time of every cage made
    /// from it.
    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Generates a verified cage from this voxelization (Alg. 1 from 2.2 on), with the leaves
    /// `params.refine` chooses sliced further (3.4, Fig. 18) when it chooses any. `params.voxel`
    /// must be the voxel parameters this was made with ([`Error::VoxelParamsMismatch`]
    /// otherwise). A cage that fails verification is returned only inside
    /// [`Error::Unverified`].
    ///
    /// With several clusters of parts, every cluster's tree is built, then refined, merged,
    /// united, improved and verified on its own, and the cages are joined into one, verified
    /// again as one against the whole model. The tree ids are those of the joined tree (every
    /// cluster's nodes in turn, then the nodes a refinement added), so `params.refine` names
    /// leaves as the `--obbs` output of the same run without refinement does; a vertex budget
    /// is shared among the clusters in proportion to their leaf boxes (at least 4 each).
    /// Clusters whose cages' bounding boxes meet, and a cluster whose run fails, are merged
    /// (with each other, or with the nearest cluster) and run again as one, down to one grid
    /// for the whole model; the report says so ([`RunInfo::parts`]).
    pub fn cage(&self, params: &CageParams) -> Result<Cage, Error> {
        self.cage_with(params, &Backends::default())
    }

    /// As [`Voxelized::cage`], with the union and the improvement of `backends`
    /// ([`Backends`]): the same stages, repairs, verification and report around them.
    pub fn cage_with(&self, params: &CageParams, backends: &Backends) -> Result<Cage, Error> {
        let start = Instant::now();
        self.check(params)?;
        let clock = Clock {
            voxelized: self.seconds,
            start,
        };
        let (grids, voxels) = match &self.grids {
            Grids::One(grid) => {
                let stages = Stages::new(grid, self.model, params, backends, clock);
                let cage = recipe::cage(stages, Start::Build);
                return self.one_grid_info(cage);
            }
            Grids::Clusters(grids, voxels) => (grids, voxels),
        };
        let (model, parts) = (self.model, self.parts);
        clusters::cage(model, grids.clone(), voxels, params, backends, parts, clock)
    }

    /// Local modification (3.4, Fig. 18): slices the leaves `params.refine` chooses of `tree`
    /// (a cage's tree from this voxelization, refined before or not) further by the slicing
    /// rule, then merges, unites, improves and verifies as [`Voxelized::cage`] does. Every
    /// other leaf keeps its box to the bit; new nodes get new ids, after the tree's. An unknown
    /// leaf id or a region without a leaf is an input error listing the leaves' ids. A model
    /// on several grids ([`VoxelParams::parts`]) has no one tree to refine: give the leaves in
    /// `params.refine` to [`Voxelized::cage`] instead ([`Error::RefineClusters`] otherwise).
    pub fn refine(&self, tree: &ObbTree, params: &CageParams) -> Result<Cage, Error> {
        let start = Instant::now();
        self.check(params)?;
        let grid = match &self.grids {
            Grids::One(grid) => grid,
            Grids::Clusters(c, _) => return Err(Error::RefineClusters { clusters: c.len() }),
        };
        let clock = Clock {
            voxelized: self.seconds,
            start,
        };
        let cage = recipe::cage(
            Stages::new(grid, self.model, params, &Backends::default(), clock),
            Start::Refine(tree),
        );
        self.one_grid_info(cage)
    }

    /// Refuses parameters this voxelization was not made with, or out of range.
    fn check(&self, params: &CageParams) -> Result<(), Error> {
        if params.voxel != self.params {
            return Err(Error::VoxelParamsMismatch);
        }
        params.validate()
    }

    /// A cage of the whole model on one grid, with the parts said in its report when the
    /// model has several.
    fn one_grid_info(&self, cage: Result<Cage, Error>) -> Result<Cage, Error> {
        let merged = self.merged.clone();
        clusters::with_parts_info(cage, self.model, self.parts, self.params.parts, merged)
    }
}

impl Grid {
    /// Voxelizes `model` (the whole model, or a cluster of its parts) in its initial frame and
    /// forms the point set P (2.1).
    /// With `threads` 2 or more, on the cores and the genus beside (the same grid).
    pub(crate) fn new(model: &Mesh, params: &VoxelParams, threads: u32) -> Result<Grid, Error> {
        let t = Instant::now();
        let (voxels, model_genus) = if threads >= 2 {
            std::thread::scope(|scope| {
                let genus = std::thread::Builder::new()
                    .spawn_scoped(scope, || model.genus())
                    .ok();
                let voxels = voxel::voxelize_on(model, params, threads);
                let genus = match genus {
                    Some(g) => g.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                    None => model.genus(),
                };
                (voxels, genus)
            })
        } else {
            (voxel::voxelize(model, params), model.genus())
        };
        let voxels = voxels?;
        let vertices = model
            .positions()
            .iter()
            .map(|&p| DVec3::from_array(p))
            .collect();
        Ok(Grid {
            voxels,
            vertices,
            model_genus,
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// The OBB tree of this grid (2.2, 2.3).
    pub(crate) fn tree(&self, params: &CageParams) -> Result<ObbTree, Error> {
        Ok(tree::build_tree(
            &self.voxels,
            &self.vertices,
            &params.tree,
        )?)
    }

    /// `tree` with the leaves `refine` chooses sliced further (3.4, Fig. 18).
    pub(crate) fn refine(
        &self,
        tree: &ObbTree,
        refine: &RefineParams,
        params: &CageParams,
    ) -> Result<(ObbTree, Refinement), Error> {
        Ok(tree::refine_tree(
            &self.voxels,
            &self.vertices,
            tree,
            refine,
            &params.tree,
        )?)
    }

    /// The wall-clock time of this grid's voxelization, in seconds.
    pub(crate) fn seconds(&self) -> f64 {
        self.seconds
    }
}
