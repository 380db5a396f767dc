//! Voxelization of the model in its initial frame, and the point set P (paper 2.1).
//!
//! The grid is laid in the initial box (the smaller of the PCA box of the mesh vertices and the
//! axis-aligned box; the paper takes the PCA box), padded by one layer of cells so that the flood
//! fill starts outside the model.
//! Feature voxels are those whose closed cube meets a triangle (separating-axis test on a cube
//! grown by a few ulps, so the test errs on the side of "meets"); outer voxels are reached from the
//! grid border through non-feature voxels across faces; inner voxels are the rest.
//!
//! An open model is closed first, as the paper asks (2.1, 3.7): its boundary loops are filled
//! ([`holes`]), and the cells the fill meets wall the flood fill too, so the inside no longer
//! leaks out through the holes. The fill is used for nothing else: its cells become inner
//! voxels (part of the solid, so the boxes cover the holes), the feature voxels stay those of
//! the model's own triangles, and the cage is verified against the model as given.

pub mod holes;
pub mod parts;

use crate::mesh::Mesh;
use crate::obb::{principal_axes, AxisBounds, Obb};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use thiserror::Error;

/// How the voxel edge length is chosen (paper 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VoxelSize {
    /// `n` cells along the longest edge of the initial box, so the edge length is that edge over
    /// `n`. At least 2. Ours: the grid size no longer depends on the mesh density.
    Resolution(u32),
    /// An absolute edge length, in model units; finite and > 0. Ours.
    ModelUnits(f64),
    /// The paper's rule (2.1): the smallest distance between two distinct mesh vertices, in
    /// model units. On dense meshes it gives grids far over [`VoxelParams::max_cells`].
    MinVertexDistance,
}

/// Default number of cells along the longest edge of the initial box (used by
/// [`VoxelParams::default`]). Ours, not the paper's: the paper's rule
/// ([`VoxelSize::MinVertexDistance`]) makes grids of hundreds of millions to billions of cells on
/// dense meshes. Measured over the test catalogue, 48 separates limbs as well as 64 and 96 with
/// fewer boxes, and stays well under a second (docs/tuning.md, "Why the default resolution is 48").
pub const DEFAULT_RESOLUTION: u32 = 48;

/// What to do when the voxel size asked for makes a grid over [`VoxelParams::max_cells`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum OverCap {
    /// Fail with [`VoxelError::TooManyCells`] (ours: a size a user chose is never changed
    /// behind their back).
    #[cfg_attr(feature = "cli", value(help = "Fail with an error"))]
    Refuse,
    /// Take the finest grid under the cap instead, and say so in [`Voxels::coarsened_from`]
    /// (the paper profile: the paper's voxel size makes grids of billions of cells on dense
    /// meshes).
    #[cfg_attr(feature = "cli", value(help = "Take the finest grid under the cap"))]
    Coarsen,
}

/// Parameters of the voxelization stage (paper 2.1). `Default` is ours; the paper's voxel size
/// is `VoxelSize::MinVertexDistance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoxelParams {
    /// Voxel edge length rule (2.1). Default `Resolution(`[`DEFAULT_RESOLUTION`]`)`, 48 cells
    /// along the longest edge of the initial box: ours, see [`DEFAULT_RESOLUTION`] for why. The
    /// paper's rule is [`VoxelSize::MinVertexDistance`]. Range: see each [`VoxelSize`] variant.
    pub size: VoxelSize,
    /// Largest number of grid cells allowed, padding included; beyond it the stage fails with
    /// [`VoxelError::TooManyCells`] instead of exhausting memory. Unit: cells; any value >= 1.
    /// Default 64 Mi (67 108 864) cells, about 0.4 GB of grid data. Ours: the paper has no cap.
    pub max_cells: u64,
    /// A grid over the cap is refused, or coarsened to the finest under it. Default
    /// [`OverCap::Refuse`], ours; the paper profile coarsens.
    pub over_cap: OverCap,
    /// Point clouds only (3.3): the radius, in cells, of the closing (a dilation, then an
    /// erosion, by a cube of side `2r + 1`) that seals the shell of point cells before the
    /// inside is found. A sampled surface leaves cells it passes through without a sample, and
    /// the flood fill would leak through them; the closing bridges gaps up to `2r` cells wide
    /// and adds no cell farther than `r` from a point cell. Default 1, ours (the paper does
    /// not say how it finds a cloud's inside); 0 turns it off. Range: 0 to 8.
    pub cloud_closing: u32,
    /// Meshes only (2.1, 3.7): fill the model's boundary loops ([`holes::fill`], the
    /// triangulation of least area over each loop's vertices) and let the fill wall the flood
    /// fill, so an open model gets an inside. Default `true` in both profiles: the paper closes
    /// an open model before voxelizing it ("an open model should be repaired to be closed in
    /// advance", 2.1; 3.7); the least-area fill is our choice of repair, the paper refers to a
    /// survey (Ref. \[14\]). `false` voxelizes the model as given, where the inside leaks out
    /// through the holes and the boxes follow the surface only. A closed model has no loop:
    /// this changes nothing for it.
    pub fill_holes: bool,
    /// Meshes only: one grid over the whole model, or one per cluster of its connected parts
    /// ([`parts`]), each cluster run through the whole pipeline and the cages joined into one.
    /// Default [`parts::Parts::Clusters`] with gap [`parts::DEFAULT_GAP`] (ours: parts far apart
    /// get a cage each that follows them, instead of one box around all); the paper profile
    /// lays [`parts::Parts::OneGrid`], as the paper does (2.1). A model of one part, and a
    /// point cloud, has one grid either way.
    pub parts: parts::Parts,
}

impl VoxelParams {
    /// The paper's voxel size (2.1): the smallest distance between two mesh vertices, on the
    /// finest grid under the cell cap where that one is over it.
    pub fn paper() -> VoxelParams {
        VoxelParams {
            size: VoxelSize::MinVertexDistance,
            over_cap: OverCap::Coarsen,
            parts: parts::Parts::OneGrid,
            ..VoxelParams::default()
        }
    }
}

impl Default for VoxelParams {
    fn default() -> Self {
        VoxelParams {
            size: VoxelSize::Resolution(DEFAULT_RESOLUTION),
            max_cells: 64 << 20,
            over_cap: OverCap::Refuse,
            cloud_closing: 1,
            fill_holes: true,
            parts: parts::Parts::default(),
        }
    }
}

/// Why the voxelization could not be done; all of these are caused by the input or parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum VoxelError {
    /// The initial box is flat: its shortest edge is at most 1e-9 of its longest. Only the
    /// planner of a model's clusters meets it ([`initial_box`]): a flat part is voxelized with
    /// the nearest other part; a flat model alone gets a slab ([`initial_box_or_slab`]).
    #[error("all points are coplanar (the model is flat: thickness {thickness:.3e} against size {size:.3e}); a cage needs a solid")]
    Flat {
        /// Shortest edge of the initial box, in model units.
        thickness: f64,
        /// Longest edge of the initial box, in model units.
        size: f64,
    },
    /// All points lie on one line, or on one point: the initial box's middle edge is at most
    /// 1e-9 of its longest. A flat model gets a slab cage; a line has no footprint to cage.
    #[error("all points lie on one line (width {width:.3e} against length {length:.3e}); a cage needs a model that spans a plane at least")]
    Collinear {
        /// Middle edge of the initial box, in model units.
        width: f64,
        /// Longest edge of the initial box, in model units.
        length: f64,
    },
    /// The model is smaller than [`crate::mesh::MIN_SIZE`] across.
    #[error("the model is {size:.3e} across, below the 1e-50 the stages compute safely at; scale the model up")]
    TooSmall {
        /// Longest edge of the initial box, in model units.
        size: f64,
    },
    /// The grid would exceed [`VoxelParams::max_cells`].
    #[error("the voxel grid would have {cells} cells, over the cap of {cap}; use a coarser --resolution or a larger --voxel-size")]
    TooManyCells {
        /// Cells the grid would have, padding included (`u64::MAX` when one axis alone is over
        /// the cap).
        cells: u64,
        /// The cap, [`VoxelParams::max_cells`].
        cap: u64,
    },
    /// [`VoxelSize::ModelUnits`] is not a finite length > 0.
    #[error("invalid voxel size {0}: it must be a positive finite number")]
    BadSize(f64),
    /// [`VoxelSize::Resolution`] is below 2.
    #[error("invalid resolution {0}: it must be at least 2 cells")]
    BadResolution(u32),
    /// A point cloud with fewer than four distinct points.
    #[error("the point cloud has {0} distinct point(s); a cage needs at least 4")]
    TooFewPoints(usize),
    /// [`VoxelParams::cloud_closing`] over 8 cells.
    #[error("invalid cloud closing {0}: it must be 0 to 8 cells")]
    BadClosing(u32),
    /// [`parts::Parts::Clusters`] with a gap that is not a finite number >= 0.
    #[error("invalid parts gap {0}: it must be a finite number >= 0 (a multiple of the larger part's size)")]
    BadGap(f64),
    /// [`parts::Parts::Clusters`] with a cell budget that is not a finite number > 0.
    #[error("invalid parts cell budget {0}: it must be a finite number > 0 (a multiple of resolution^3 cells)")]
    BadBudget(f64),
    /// [`VoxelSize::MinVertexDistance`] on a model whose vertices all coincide.
    #[error("the minimum vertex distance is not defined: the model has fewer than two distinct vertices")]
    NoVertexDistance,
}

/// What the voxelization found of an open model's holes and did about them (2.1, 3.7).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Holes {
    /// Edges that exactly one triangle uses; 0 for a closed model or a point cloud.
    pub boundary_edges: usize,
    /// Boundary loops those edges form ([`holes::boundary_loops`]).
    pub boundary_loops: usize,
    /// The loops were filled for the flood fill ([`VoxelParams::fill_holes`] and at least one
    /// loop).
    pub filled: bool,
    /// Triangles of the fill ([`holes::fill`]: n - 2 for a loop of n >= 3 vertices, an open
    /// chain counted with its missing edge); 0 when not filled.
    pub filled_triangles: usize,
    /// Cells the fill meets that no model triangle meets: inner voxels now (cells of a hole
    /// that the feature cells sealed already were inner before too).
    pub filled_cells: usize,
}

/// Classification of one grid cell (2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoxelKind {
    /// Reached from the grid border through non-feature cells, across faces.
    Outer,
    /// The closed cube meets a triangle of the mesh, or holds a point of a point cloud.
    Feature,
    /// Neither: enclosed by feature cells.
    Inner,
}

/// The classified grid, the output of [`voxelize`]; [`point_set`] derives P from it.
#[derive(Debug, Clone)]
pub struct Voxels {
    /// The initial box of the model, axes sorted longest first (its axes are the grid axes).
    pub initial_box: Obb,
    /// World position of the minimum corner of cell (0, 0, 0), in model units.
    pub origin: DVec3,
    /// Grid axes (world directions of the cell index axes), right-handed orthonormal.
    pub axes: [DVec3; 3],
    /// Cell edge length, in model units.
    pub size: f64,
    /// Number of cells along each axis, padding included.
    pub dims: [usize; 3],
    /// One kind per cell, `dims[0] * dims[1] * dims[2]` of them, x fastest (see
    /// [`Voxels::index`]).
    pub kinds: Vec<VoxelKind>,
    /// Number of feature cells.
    pub feature_count: usize,
    /// Number of inner cells.
    pub inner_count: usize,
    /// The edge length asked for, in model units, when its grid was over the cell cap and the
    /// grid was coarsened to `size` ([`OverCap::Coarsen`]); `None` otherwise.
    pub coarsened_from: Option<f64>,
    /// The model's boundary loops and their fill ([`VoxelParams::fill_holes`]).
    pub holes: Holes,
    /// The model is thinner than one cell along the grid's third axis (the initial box's
    /// shortest edge), and only along it, or flat ([`is_slab`]): a plane, a disk, a sheet, a
    /// cloth. Its grid then has three cells across
    /// that axis, the model's layer and one inner layer on each side, so that the boxes make a
    /// slab around the model's footprint with room on both sides (ours; see [`slab_extents`]).
    pub slab: bool,
}

impl Voxels {
    /// A point in grid units: cell `(i, j, k)` spans `[i, i + 1] x [j, j + 1] x [k, k + 1]`.
    pub(crate) fn to_grid(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        DVec3::new(
            d.dot(self.axes[0]),
            d.dot(self.axes[1]),
            d.dot(self.axes[2]),
        ) / self.size
    }

    /// Per axis, the cells whose cube, grown by `margin` on every side, a box from `lo` to `hi`
    /// can meet (all in grid units, see [`Voxels::to_grid`]), clamped to the grid.
    pub(crate) fn cells_near(
        &self,
        lo: DVec3,
        hi: DVec3,
        margin: f64,
    ) -> [std::ops::RangeInclusive<usize>; 3] {
        [0, 1, 2].map(|k| {
            let first = (lo[k] - margin).floor().max(0.0) as usize;
            let last = ((hi[k] + margin).floor().max(0.0) as usize).min(self.dims[k] - 1);
            first..=last
        })
    }

    /// Linear index (into `kinds`) of cell `(i, j, k)`.
    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Cell coordinates of a linear index.
    pub fn cell(&self, index: usize) -> [usize; 3] {
        [
            index % self.dims[0],
            (index / self.dims[0]) % self.dims[1],
            index / (self.dims[0] * self.dims[1]),
        ]
    }

    /// World position of a cell centre, in model units.
    pub fn center(&self, c: [usize; 3]) -> DVec3 {
        (0..3).fold(self.origin, |p, k| {
            p + self.axes[k] * ((c[k] as f64 + 0.5) * self.size)
        })
    }

    /// Half of the extent of one cell projected on the unit world direction `a`, in model units.
    pub(crate) fn half_projection(&self, a: DVec3) -> f64 {
        0.5 * self.size * (0..3).map(|k| a.dot(self.axes[k]).abs()).sum::<f64>()
    }

    /// Linear indices of the solid cells (feature and inner), in grid order.
    pub(crate) fn solid_cells(&self) -> Vec<u32> {
        (0..self.kinds.len())
            .filter(|&i| self.kinds[i] != VoxelKind::Outer)
            .map(|i| i as u32)
            .collect()
    }
}

/// The fewest cells a grid can have: one cell and a padding cell on each side, along each axis.
const MIN_GRID_CELLS: u64 = 27;

/// The grid for cells of `size` over a box of `extents`, with a padding cell on every side:
/// its dims and its cell count, or [`VoxelError::TooManyCells`] over `max_cells` (the count
/// saturated at `u64::MAX`).
fn grid_dims(
    extents: [f64; 3],
    size: f64,
    max_cells: u64,
) -> Result<([usize; 3], u64), VoxelError> {
    let mut dims = [0usize; 3];
    let mut estimate: f64 = 1.0;
    for k in 0..3 {
        let n = (extents[k] / size).ceil().max(1.0) + 2.0;
        dims[k] = n.min(usize::MAX as f64) as usize;
        estimate *= n;
    }
    if estimate > max_cells as f64 {
        return Err(VoxelError::TooManyCells {
            cells: estimate.min(u64::MAX as f64) as u64,
            cap: max_cells,
        });
    }
    Ok((dims, dims.iter().map(|&d| d as u64).product()))
}

/// Voxelizes `mesh` in its initial box (paper 2.1, Alg. 1 line 1). The mesh must have at least
/// one triangle; every error is caused by the input or `params`.
pub fn voxelize(mesh: &Mesh, params: &VoxelParams) -> Result<Voxels, VoxelError> {
    voxelize_on(mesh, params, 1)
}

/// As [`voxelize`], the triangles' cells marked on `threads` threads of rayon's pool (1: here
/// alone, with no thread started). The same voxels with any count: a cell is marked when a
/// triangle meets it, whichever thread tests it.
pub fn voxelize_on(mesh: &Mesh, params: &VoxelParams, threads: u32) -> Result<Voxels, VoxelError> {
    let cloud = mesh.is_point_cloud();
    if cloud && mesh.positions().len() < 4 {
        return Err(VoxelError::TooFewPoints(mesh.positions().len()));
    }
    if params.cloud_closing > 8 {
        return Err(VoxelError::BadClosing(params.cloud_closing));
    }
    let initial_box = initial_box_or_slab(mesh)?;
    let longest = 2.0
        * initial_box
            .half_extents()
            .iter()
            .cloned()
            .fold(0.0, f64::max);
    let size = match params.size {
        VoxelSize::Resolution(n) if n < 2 => return Err(VoxelError::BadResolution(n)),
        VoxelSize::Resolution(n) => longest / n as f64,
        VoxelSize::ModelUnits(s) if !(s.is_finite() && s > 0.0) => {
            return Err(VoxelError::BadSize(s))
        }
        VoxelSize::ModelUnits(s) => s,
        VoxelSize::MinVertexDistance => {
            min_vertex_distance(mesh.positions()).ok_or(VoxelError::NoVertexDistance)?
        }
    };
    let extents = [0, 1, 2].map(|k| initial_box.hi[k] - initial_box.lo[k]);
    let (mut size, mut coarsened_from) = (size, None);
    let (dims, cells) = loop {
        match grid_dims(slab_extents(extents, size), size, params.max_cells) {
            Ok(grid) => break grid,
            // The coarsest grid, one cell and its padding along each axis, has 27 cells: under a
            // cap below that no grid fits, and coarsening could not end.
            Err(VoxelError::TooManyCells { cells, cap })
                if params.over_cap == OverCap::Coarsen && cap < MIN_GRID_CELLS =>
            {
                return Err(VoxelError::TooManyCells { cells, cap })
            }
            Err(VoxelError::TooManyCells { cells, .. }) if params.over_cap == OverCap::Coarsen => {
                // Over the cap: grow the cell by the cube root of the excess (a hair more, so
                // that the next grid is under it), until one is.
                coarsened_from.get_or_insert(size);
                let excess = (cells as f64 / params.max_cells as f64).max(1.0 + 1e-6);
                size *= excess.cbrt() * (1.0 + 1e-3);
            }
            Err(e) => return Err(e),
        }
    };
    let axes = initial_box.axes;
    // Centre the model in the grid: the padding is at least one full cell on every side.
    let origin = (0..3).fold(initial_box.center(), |p, k| {
        p - axes[k] * (0.5 * dims[k] as f64 * size)
    });
    let mut voxels = Voxels {
        initial_box,
        origin,
        axes,
        size,
        dims,
        kinds: vec![VoxelKind::Inner; cells as usize],
        feature_count: 0,
        inner_count: 0,
        coarsened_from,
        holes: Holes::default(),
        slab: is_slab(extents, size),
    };
    let feature = if cloud {
        point_cells(mesh, &voxels)
    } else {
        triangle_cells(mesh, &voxels, threads)
    };
    // The walls of the flood fill: the feature cells, sealed first for a point cloud, and with
    // the fill of an open mesh's holes.
    let walls = if cloud && params.cloud_closing > 0 {
        closing(&feature, dims, params.cloud_closing as usize)
    } else if cloud {
        feature.clone()
    } else {
        let (walls, found) = filled_walls(mesh, &voxels, &feature, params.fill_holes);
        voxels.holes = found;
        walls
    };
    // A slab's footprint, thickened by a cell on each side: inner cells, as a fill's are.
    let walls = if voxels.slab {
        sweep(&walls, dims, 2, 1, true)
    } else {
        walls
    };
    for (kind, &wall) in voxels.kinds.iter_mut().zip(&walls) {
        if wall {
            *kind = VoxelKind::Feature;
        }
    }
    flood_outer(&mut voxels);
    // The cells the closing or a hole's fill added hold no point and meet no triangle of the
    // model: they are part of the solid, as inner cells.
    for ((kind, &wall), &f) in voxels.kinds.iter_mut().zip(&walls).zip(&feature) {
        if wall && !f {
            *kind = VoxelKind::Inner;
        }
    }
    voxels.feature_count = voxels
        .kinds
        .iter()
        .filter(|&&k| k == VoxelKind::Feature)
        .count();
    voxels.inner_count = voxels
        .kinds
        .iter()
        .filter(|&&k| k == VoxelKind::Inner)
        .count();
    Ok(voxels)
}

/// Point set P (paper 2.1): the mesh vertices, then the centres of the inner cells, in model
/// units. [`crate::stages::tree::build_tree`] takes the vertices and the grid instead, and forms
/// each node's share of P itself.
pub fn point_set(mesh: &Mesh, voxels: &Voxels) -> Vec<DVec3> {
    let vertices = mesh.positions().iter().map(|&p| DVec3::from_array(p));
    let inner = (0..voxels.kinds.len())
        .filter(|&i| voxels.kinds[i] == VoxelKind::Inner)
        .map(|i| voxels.center(voxels.cell(i)));
    vertices.chain(inner).collect()
}

/// Whether a model of initial box `extents` (longest first) is a slab at cells of `size`
/// ([`Voxels::slab`]): thinner than a cell in one direction only (a plane, a sheet), or flat.
/// A model thinner than a cell in two directions (a rod, spheres in a row far apart) has its
/// one-cell grid as before.
pub(crate) fn is_slab(extents: [f64; 3], size: f64) -> bool {
    extents[2] < size && (extents[1] >= size || extents[2] <= 1e-9 * extents[0])
}

/// The extents the grid is laid over: the initial box's, with a slab's thickness (under one
/// `size` cell, [`Voxels::slab`]) raised to 2.5 cells, so that its grid has three cells across
/// and the model's layer in the middle one (2.5 rather than 3: its cells, ceil(2.5) = 3, do not
/// depend on the rounding of the division).
fn slab_extents(extents: [f64; 3], size: f64) -> [f64; 3] {
    if is_slab(extents, size) {
        [extents[0], extents[1], 2.5 * size]
    } else {
        extents
    }
}

/// The initial box of a model that may be flat: [`initial_box`], or, for a model whose points
/// all lie on one plane, the smaller box of zero thickness (the PCA box of a tilted plane),
/// axes sorted longest first. A model on one line is refused ([`VoxelError::Collinear`]).
pub(crate) fn initial_box_or_slab(mesh: &Mesh) -> Result<Obb, VoxelError> {
    match initial_box(mesh) {
        Err(VoxelError::Flat { .. }) => {
            let flat = smaller_box(mesh, true).sorted_longest_first();
            let [length, width] = [0, 1].map(|k| flat.hi[k] - flat.lo[k]);
            if !(length > 0.0) || width <= 1e-9 * length {
                return Err(VoxelError::Collinear { width, length });
            }
            Ok(flat)
        }
        other => other,
    }
}

/// The smaller (by volume) of the PCA box of the vertices and the axis-aligned box, refused
/// when it is flat ([`VoxelError::Flat`]; [`initial_box_or_slab`] takes flat models).
pub(crate) fn initial_box(mesh: &Mesh) -> Result<Obb, VoxelError> {
    let best = smaller_box(mesh, false);
    let size = best.half_extents().iter().cloned().fold(0.0, f64::max);
    let thickness = best
        .half_extents()
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    if size > 0.0 && 2.0 * size < crate::mesh::MIN_SIZE {
        return Err(VoxelError::TooSmall { size: 2.0 * size });
    }
    if !(size > 0.0) || thickness <= 1e-9 * size {
        return Err(VoxelError::Flat {
            thickness: 2.0 * thickness,
            size: 2.0 * size,
        });
    }
    Ok(best.sorted_longest_first())
}

/// The area of a box's largest face: how two flat boxes are compared (their volumes are 0, and
/// a line's PCA box has no area where its axis-aligned box may have one).
fn footprint(b: &Obb) -> f64 {
    let mut e = [0, 1, 2].map(|k| b.hi[k] - b.lo[k]);
    e.sort_by(|x, y| y.total_cmp(x));
    e[0] * e[1]
}

/// The smaller, by volume, of the PCA box of the vertices and the axis-aligned box; of two
/// equal, the axis-aligned one, or, when `flat` (a flat model: both may have volume 0), the one
/// of the smaller [`footprint`].
fn smaller_box(mesh: &Mesh, flat: bool) -> Obb {
    let points = mesh.positions().iter().map(|&p| DVec3::from_array(p));
    let mut aabb = AxisBounds::new([DVec3::X, DVec3::Y, DVec3::Z]);
    points.clone().for_each(|p| aabb.add_point(p));
    let aabb = aabb.to_obb().expect("a mesh has at least one vertex");
    match principal_axes(points.clone()) {
        Some(pca) => {
            let mut bounds = AxisBounds::new(pca.axes);
            points.for_each(|p| bounds.add_point(p));
            let pca_box = bounds.to_obb().expect("non-empty");
            let (v, w) = (pca_box.volume(), aabb.volume());
            if v < w || (flat && v == w && footprint(&pca_box) < footprint(&aabb)) {
                pca_box
            } else {
                aabb
            }
        }
        None => aabb,
    }
}

/// Smallest distance between two distinct vertices, by a sweep along x.
fn min_vertex_distance(positions: &[[f64; 3]]) -> Option<f64> {
    let mut p: Vec<DVec3> = positions.iter().map(|&q| DVec3::from_array(q)).collect();
    p.sort_by(|a, b| a.x.total_cmp(&b.x));
    let mut best = f64::INFINITY;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            if p[j].x - p[i].x >= best {
                break;
            }
            let d = p[i].distance(p[j]);
            if d > 0.0 && d < best {
                best = d;
            }
        }
    }
    best.is_finite().then_some(best)
}

/// For a point cloud (3.3), the cells whose closed cube (grown a hair, as for triangles) holds
/// a point: one cell for most points, up to eight for a point on a cell corner.
fn point_cells(mesh: &Mesh, voxels: &Voxels) -> Vec<bool> {
    let mut is_feature = vec![false; voxels.kinds.len()];
    for &p in mesh.positions() {
        let g = voxels.to_grid(DVec3::from_array(p));
        let [xs, ys, zs] = voxels.cells_near(g, g, 1e-9);
        for z in zs {
            for y in ys.clone() {
                for x in xs.clone() {
                    is_feature[voxels.index([x, y, z])] = true;
                }
            }
        }
    }
    is_feature
}

/// The morphological closing of `cells` (a dilation, then an erosion, by the cube of side
/// `2r + 1`), with every cell of `cells` kept: each pass is separable, one axis at a time, and
/// outside the grid counts as empty.
fn closing(cells: &[bool], dims: [usize; 3], r: usize) -> Vec<bool> {
    let mut out = cells.to_vec();
    for grow in [true, false] {
        for axis in 0..3 {
            out = sweep(&out, dims, axis, r, grow);
        }
    }
    // Next to the grid's border the erosion can take back a cell of its own input.
    for (o, &c) in out.iter_mut().zip(cells) {
        *o |= c;
    }
    out
}

/// One axis of a dilation (`grow`: any cell within `r` along `axis` is set) or an erosion (all
/// are); cells beyond the grid are empty.
fn sweep(cells: &[bool], dims: [usize; 3], axis: usize, r: usize, grow: bool) -> Vec<bool> {
    let [nx, ny, _] = dims;
    let stride = [1, nx, nx * ny][axis];
    let n = dims[axis] as isize;
    (0..cells.len())
        .map(|i| {
            let at = ((i / stride) % dims[axis]) as isize;
            let mut window = (-(r as isize)..=r as isize).map(|d| {
                let j = at + d;
                if j < 0 || j >= n {
                    false
                } else {
                    cells[(i as isize + d * stride as isize) as usize]
                }
            });
            if grow {
                window.any(|c| c)
            } else {
                window.all(|c| c)
            }
        })
        .collect()
}

/// The walls of a mesh's flood fill (2.1, 3.7): its feature cells, and, when `fill` is on and
/// the mesh has boundary loops, the cells their fill meets; with what was found and done.
fn filled_walls(mesh: &Mesh, voxels: &Voxels, feature: &[bool], fill: bool) -> (Vec<bool>, Holes) {
    let loops = holes::boundary_loops(mesh);
    let mut found = Holes {
        boundary_edges: loops
            .iter()
            .map(|l| l.vertices.len() - usize::from(!l.closed))
            .sum(),
        boundary_loops: loops.len(),
        ..Holes::default()
    };
    let mut walls = feature.to_vec();
    if fill && !loops.is_empty() {
        let triangles = holes::fill(mesh, &loops);
        let marked = cells_meeting(
            &walls,
            triangles.len(),
            |i| triangles[i].map(|p| voxels.to_grid(p)),
            voxels,
            1,
        );
        walls = marked;
        found.filled = true;
        found.filled_triangles = triangles.len();
        found.filled_cells = walls
            .iter()
            .zip(feature)
            .filter(|&(&w, &f)| w && !f)
            .count();
    }
    (walls, found)
}

/// For a mesh (2.1), the cells whose closed cube meets a triangle, on `threads` threads.
fn triangle_cells(mesh: &Mesh, voxels: &Voxels, threads: u32) -> Vec<bool> {
    let to_grid = |p: [f64; 3]| voxels.to_grid(DVec3::from_array(p));
    let grid: Vec<DVec3> = mesh.positions().iter().map(|&p| to_grid(p)).collect();
    let none = vec![false; voxels.kinds.len()];
    let triangles = mesh.triangles();
    let triangle = |i: usize| triangles[i].map(|v| grid[v as usize]);
    cells_meeting(&none, triangles.len(), triangle, voxels, threads)
}

/// `cells` with every cell set whose closed cube meets one of the `count` triangles
/// `triangle(i)` (in grid units, see [`Voxels::to_grid`]): each triangle is visited once, with
/// the cells of its box; with `threads` 2 or more, the triangles are shared among rayon's
/// threads in chunks, and a cell is set by whichever finds it first (the same cells).
fn cells_meeting(
    cells: &[bool],
    count: usize,
    triangle: impl Fn(usize) -> [DVec3; 3] + Sync,
    voxels: &Voxels,
    threads: u32,
) -> Vec<bool> {
    // Triangles a task takes at once: enough to outweigh the task's cost.
    const CHUNK: usize = 4096;
    let marked: Vec<AtomicBool> = cells.iter().map(|&c| AtomicBool::new(c)).collect();
    let mark = |range: std::ops::Range<usize>| {
        for i in range {
            mark_cells(&marked, &triangle(i), voxels);
        }
    };
    if threads >= 2 && count > CHUNK {
        (0..count.div_ceil(CHUNK))
            .into_par_iter()
            .for_each(|c| mark(c * CHUNK..((c + 1) * CHUNK).min(count)));
    } else {
        mark(0..count);
    }
    marked.into_iter().map(AtomicBool::into_inner).collect()
}

/// Sets every cell whose closed cube meets `tri` (in grid units).
fn mark_cells(is_feature: &[AtomicBool], tri: &[DVec3; 3], voxels: &Voxels) {
    // In grid units a cell is the unit cube; grow it slightly so rounding in the frame change
    // can only add cells, never drop one.
    let half = 0.5 + 1e-9;
    let lo = tri[0].min(tri[1]).min(tri[2]);
    let hi = tri[0].max(tri[1]).max(tri[2]);
    let [xs, ys, zs] = voxels.cells_near(lo, hi, half - 0.5);
    for z in zs {
        for y in ys.clone() {
            for x in xs.clone() {
                let cell = &is_feature[voxels.index([x, y, z])];
                if cell.load(Ordering::Relaxed) {
                    continue;
                }
                let c = DVec3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5);
                if triangle_meets_cube(tri, c, half) {
                    cell.store(true, Ordering::Relaxed);
                }
            }
        }
    }
}

/// Separating-axis test of a triangle against the axis-aligned cube of centre `c` and half side
/// `h` (the 13 axes: 3 cube normals, the triangle normal, 9 edge cross products).
pub(crate) fn triangle_meets_cube(tri: &[DVec3; 3], c: DVec3, h: f64) -> bool {
    let v = [tri[0] - c, tri[1] - c, tri[2] - c];
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    let separated = |axis: DVec3| {
        let r = h * (axis.x.abs() + axis.y.abs() + axis.z.abs());
        let p = [v[0].dot(axis), v[1].dot(axis), v[2].dot(axis)];
        let (min, max) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
        min > r || max < -r
    };
    for k in 0..3 {
        let axis = DVec3::AXES[k];
        if separated(axis) {
            return false;
        }
    }
    if separated(e[0].cross(e[1])) {
        return false;
    }
    for edge in e {
        for k in 0..3 {
            let axis = DVec3::AXES[k].cross(edge);
            if axis != DVec3::ZERO && separated(axis) {
                return false;
            }
        }
    }
    true
}

fn flood_outer(voxels: &mut Voxels) {
    let [nx, ny, nz] = voxels.dims;
    let mut queue = VecDeque::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let border =
                    x == 0 || y == 0 || z == 0 || x == nx - 1 || y == ny - 1 || z == nz - 1;
                let i = voxels.index([x, y, z]);
                if border && voxels.kinds[i] == VoxelKind::Inner {
                    voxels.kinds[i] = VoxelKind::Outer;
                    queue.push_back([x, y, z]);
                }
            }
        }
    }
    while let Some(c) = queue.pop_front() {
        for k in 0..3 {
            for up in [false, true] {
                let mut n = c;
                if up {
                    if n[k] + 1 >= voxels.dims[k] {
                        continue;
                    }
                    n[k] += 1;
                } else {
                    if n[k] == 0 {
                        continue;
                    }
                    n[k] -= 1;
                }
                let i = voxels.index(n);
                if voxels.kinds[i] == VoxelKind::Inner {
                    voxels.kinds[i] = VoxelKind::Outer;
                    queue.push_back(n);
                }
            }
        }
    }
}

impl std::ops::AddAssign<&Holes> for Holes {
    /// Adds the holes of another part of the model (another cluster's grid): the counts summed,
    /// filled when either was.
    fn add_assign(&mut self, other: &Holes) {
        self.boundary_edges += other.boundary_edges;
        self.boundary_loops += other.boundary_loops;
        self.filled |= other.filled;
        self.filled_triangles += other.filled_triangles;
        self.filled_cells += other.filled_cells;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn a_cube_has_a_shell_of_feature_voxels_around_inner_ones() {
        let mesh = cuboid([0.0; 3], [1.0, 1.0, 1.0]);
        let v = voxelize(
            &mesh,
            &VoxelParams {
                size: VoxelSize::Resolution(10),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(v.feature_count > 0 && v.inner_count > 0);
        // Every inner cell lies strictly inside the unit cube.
        for i in 0..v.kinds.len() {
            if v.kinds[i] == VoxelKind::Inner {
                let c = v.center(v.cell(i));
                let inside = (0..3).all(|k| c[k] > 0.0 && c[k] < 1.0);
                assert!(inside, "inner cell {i} at {c:?} is outside the cube");
            }
        }
        // No outer cell touches the cube's surface region: outer centres are at least half a
        // cell away from the cube.
        for i in 0..v.kinds.len() {
            if v.kinds[i] == VoxelKind::Outer {
                let c = v.center(v.cell(i));
                let inside = (0..3).all(|k| c[k] > -0.05 && c[k] < 1.05);
                assert!(!inside, "outer cell {i} at {c:?} overlaps the cube");
            }
        }
    }

    #[test]
    fn a_box_without_its_top_is_filled_before_the_flood() {
        let closed = cuboid([0.0; 3], [1.0, 1.0, 1.0]);
        let p = closed.positions();
        let top = |t: &[u32; 3]| t.iter().all(|&v| p[v as usize][2] == 1.0);
        let kept = closed
            .triangles()
            .iter()
            .copied()
            .filter(|t| !top(t))
            .collect();
        let open = Mesh::new(p.to_vec(), kept).unwrap();
        let params = |fill_holes| VoxelParams {
            size: VoxelSize::Resolution(10),
            fill_holes,
            ..Default::default()
        };
        let whole = voxelize(&closed, &params(true)).unwrap();
        let filled = voxelize(&open, &params(true)).unwrap();
        let leaky = voxelize(&open, &params(false)).unwrap();
        assert_eq!(whole.holes, Holes::default());
        assert_eq!(leaky.inner_count, 0, "the flood runs in through the top");
        assert_eq!((leaky.holes.boundary_loops, leaky.holes.filled), (1, false));
        // The fill lies where the top was: the same solid, its cells inner instead of feature.
        assert_eq!(
            filled.inner_count + filled.feature_count,
            whole.inner_count + whole.feature_count
        );
        assert_eq!(
            filled.holes.filled_cells,
            whole.feature_count - filled.feature_count
        );
        assert_eq!(
            (filled.holes.boundary_loops, filled.holes.filled_triangles),
            (1, 2)
        );
    }

    #[test]
    fn a_flat_mesh_gets_a_slab_of_three_layers() {
        // A triangle on a tilted plane: its grid lies in the plane, whatever the world axes.
        let n = DVec3::new(1.0, 2.0, 2.0) / 3.0;
        let (u, v) = (
            DVec3::new(2.0, -1.0, 0.0).normalize(),
            n.cross(DVec3::new(2.0, -1.0, 0.0).normalize()),
        );
        let at = |a: f64, b: f64| (u * a + v * b + n * 0.25).to_array();
        let mesh = Mesh::new(
            vec![at(0.0, 0.0), at(1.0, 0.0), at(0.0, 1.0)],
            vec![[0, 1, 2]],
        )
        .unwrap();
        let v = voxelize(&mesh, &VoxelParams::default()).unwrap();
        assert!(v.slab);
        assert!(v.axes[2].dot(n).abs() > 1.0 - 1e-9, "{:?}", v.axes);
        // Three layers and their padding: the model's in the middle, inner cells beside it.
        assert_eq!(v.dims[2], 5);
        for i in 0..v.kinds.len() {
            let [x, y, z] = v.cell(i);
            let kind = v.kinds[i];
            match z {
                2 => assert_ne!(kind, VoxelKind::Inner, "cell {x} {y} {z}"),
                1 | 3 => {
                    let middle = v.kinds[v.index([x, y, 2])];
                    assert_eq!(
                        kind == VoxelKind::Inner,
                        middle == VoxelKind::Feature,
                        "cell {x} {y} {z}"
                    );
                }
                _ => assert_eq!(kind, VoxelKind::Outer, "cell {x} {y} {z}"),
            }
        }
        assert!(v.feature_count > 0 && v.inner_count == 2 * v.feature_count);
        // A solid model is no slab, and its grid is as it was.
        let cube = voxelize(&cuboid([0.0; 3], [1.0; 3]), &VoxelParams::default()).unwrap();
        assert!(!cube.slab);
        // A line is refused.
        let line = Mesh::new(
            vec![[0.0; 3], [1.0, 1.0, 0.0], [2.0, 2.0, 0.0], [0.5, 0.5, 0.0]],
            vec![[0, 1, 2], [0, 3, 1]],
        );
        if let Ok(line) = line {
            let err = voxelize(&line, &VoxelParams::default()).unwrap_err();
            assert!(matches!(err, VoxelError::Collinear { .. }), "{err}");
        }
    }

    #[test]
    fn the_cell_cap_is_enforced() {
        let mesh = cuboid([0.0; 3], [1.0, 1.0, 1.0]);
        let params = VoxelParams {
            size: VoxelSize::Resolution(1000),
            max_cells: 1_000_000,
            over_cap: OverCap::Refuse,
            ..VoxelParams::default()
        };
        assert!(matches!(
            voxelize(&mesh, &params),
            Err(VoxelError::TooManyCells { .. })
        ));
    }

    #[test]
    fn a_cap_under_the_coarsest_grid_is_refused_not_coarsened_forever() {
        let mesh = cuboid([0.0; 3], [1.0, 1.0, 1.0]);
        for max_cells in [0, 1, 26] {
            let params = VoxelParams {
                size: VoxelSize::Resolution(1000),
                max_cells,
                over_cap: OverCap::Coarsen,
                ..VoxelParams::default()
            };
            assert!(matches!(
                voxelize(&mesh, &params),
                Err(VoxelError::TooManyCells { .. })
            ));
        }
    }

    #[test]
    fn a_grid_over_the_cap_can_be_coarsened_to_the_finest_under_it() {
        let mesh = cuboid([0.0; 3], [1.0, 1.0, 1.0]);
        let params = VoxelParams {
            size: VoxelSize::Resolution(1000),
            max_cells: 1_000_000,
            over_cap: OverCap::Coarsen,
            ..VoxelParams::default()
        };
        let v = voxelize(&mesh, &params).unwrap();
        let cells = (v.dims[0] * v.dims[1] * v.dims[2]) as u64;
        assert!(cells <= params.max_cells, "{cells} cells");
        // The finest under the cap, within the 0.1% step of the search: about 98 cells a side.
        assert!(
            cells > 900_000,
            "only {cells} cells: coarser than it needs to be"
        );
        assert_eq!(v.coarsened_from, Some(1.0 / 1000.0));
        assert!(v.size > 1.0 / 1000.0);
        let fine = voxelize(&mesh, &VoxelParams::default()).unwrap();
        assert_eq!(fine.coarsened_from, None);
    }

    #[test]
    fn min_vertex_distance_finds_the_closest_pair() {
        let p = [
            [0.0, 0.0, 0.0],
            [5.0, 0.0, 0.0],
            [5.0, 0.3, 0.4],
            [9.0, 9.0, 9.0],
        ];
        assert_eq!(min_vertex_distance(&p), Some(0.5));
    }

    #[test]
    fn separating_axes_tell_a_touching_triangle_from_a_missing_one() {
        let tri = [
            DVec3::new(0.0, 0.0, 0.6),
            DVec3::new(1.0, 0.0, 0.6),
            DVec3::new(0.0, 1.0, 0.6),
        ];
        assert!(!triangle_meets_cube(&tri, DVec3::ZERO, 0.5));
        assert!(triangle_meets_cube(&tri, DVec3::ZERO, 0.6));
        // A big triangle slicing through the cube with no vertex inside it.
        let big = [
            DVec3::new(-10.0, -10.0, 0.1),
            DVec3::new(10.0, -10.0, 0.1),
            DVec3::new(0.0, 10.0, 0.1),
        ];
        assert!(triangle_meets_cube(&big, DVec3::ZERO, 0.5));
    }

    #[test]
    fn the_closing_keeps_every_cell_and_bridges_a_gap_of_two() {
        let dims = [14, 5, 5];
        let at = |x: usize, y: usize, z: usize| x + 14 * (y + 5 * z);
        let mut cells = vec![false; 14 * 5 * 5];
        // A row along x from the border on, with a gap of two cells (x = 4, 5), then one of three
        // (x = 8 to 10).
        for x in [0, 1, 2, 3, 6, 7, 11] {
            cells[at(x, 2, 2)] = true;
        }
        for r in [1, 2] {
            let closed = closing(&cells, dims, r);
            assert!(
                cells.iter().zip(&closed).all(|(&c, &k)| !c || k),
                "r {r}: a cell was lost"
            );
            assert!(
                closed[at(4, 2, 2)] && closed[at(5, 2, 2)],
                "r {r}: the gap of two stays open"
            );
        }
        // With r = 1 the gap of three is wider than 2r: it stays open, and the closing adds
        // nothing off the row.
        let closed = closing(&cells, dims, 1);
        assert!((8..=10).all(|x| !closed[at(x, 2, 2)]));
        assert_eq!(closed.iter().filter(|&&c| c).count(), 9);
    }

    /// The points of a grid on each face of the box [0, 1]^3, `n` by `n` per face.
    fn sampled_box(n: usize) -> Mesh {
        let mut points = Vec::new();
        for face in 0..6 {
            let (axis, side) = (face / 2, (face % 2) as f64);
            for i in 0..n {
                for j in 0..n {
                    let (u, v) = ((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                    let mut p = [0.0; 3];
                    p[axis] = side;
                    p[(axis + 1) % 3] = u;
                    p[(axis + 2) % 3] = v;
                    points.push(p);
                }
            }
        }
        Mesh::new(points, Vec::new()).unwrap()
    }

    #[test]
    fn a_sampled_box_has_an_inside_once_its_shell_is_closed() {
        // A sample every 2.9 cells: the shell of point cells has gaps the flood leaks through.
        let cloud = sampled_box(7);
        let params = |closing| VoxelParams {
            size: VoxelSize::Resolution(20),
            cloud_closing: closing,
            ..VoxelParams::default()
        };
        let open = voxelize(&cloud, &params(0)).unwrap();
        let closed = voxelize(&cloud, &params(1)).unwrap();
        assert_eq!(open.inner_count, 0, "the leaky shell holds nothing");
        // The box is 20 cells wide: nearly all of its 18^3 inside cells are found.
        assert!(closed.inner_count > 17 * 17 * 17, "{}", closed.inner_count);
        assert_eq!(
            closed.feature_count, open.feature_count,
            "the same cells hold points"
        );
    }

    #[test]
    fn clouds_of_fewer_than_four_points_or_on_a_line_are_refused() {
        let three = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![]).unwrap();
        assert_eq!(
            voxelize(&three, &VoxelParams::default()).unwrap_err(),
            VoxelError::TooFewPoints(3)
        );
        let flat: Vec<[f64; 3]> = (0..20)
            .map(|i| [i as f64, (i * i % 7) as f64, 0.0])
            .collect();
        let flat = Mesh::new(flat, vec![]).unwrap();
        assert!(voxelize(&flat, &VoxelParams::default()).unwrap().slab);
        let line: Vec<[f64; 3]> = (0..20).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
        let line = Mesh::new(line, vec![]).unwrap();
        assert!(matches!(
            voxelize(&line, &VoxelParams::default()),
            Err(VoxelError::Collinear { .. })
        ));
        let bad = VoxelParams {
            cloud_closing: 9,
            ..VoxelParams::default()
        };
        assert_eq!(
            voxelize(&sampled_box(4), &bad).unwrap_err(),
            VoxelError::BadClosing(9)
        );
    }
}
