//! Cage metrics (paper 4, Table 1): counts, scaled distances, sampled Hausdorff distances,
//! volume ratio.

pub mod gaps;

use crate::distance::{error_bound, hausdorff};
use crate::mesh::Mesh;
use crate::stages::model::ModelContext;
use crate::stages::verify::edge_topology;
use gaps::{gap_points, GapParams, GapPoints};
use serde::Serialize;

/// Figures measured on a verified cage (paper 4, Table 1, and ours).
///
/// Distances are scaled: divided by the diagonal of the initial box, so they have no unit.
/// The scaled distances are the paper's (Table 1; its "Ave." and "Max" headings are swapped,
/// so compare our max with its middle column and our mean with its last). The Hausdorff
/// figures (DESIGN "Metrics") and the volume ratio are ours.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    /// Vertices of the model.
    pub model_vertices: usize,
    /// Triangles of the model.
    pub model_triangles: usize,
    /// Vertices of the cage.
    pub cage_vertices: usize,
    /// Triangles of the cage.
    pub cage_triangles: usize,
    /// Leaf OBBs of the tree; 0 for a cage not made from boxes (the voxel cage, `check`).
    pub obbs: usize,
    /// Smallest scaled distance of a cage vertex to the model surface.
    pub scaled_distance_min: f64,
    /// Mean scaled distance of the cage vertices to the model surface.
    pub scaled_distance_mean: f64,
    /// Largest scaled distance of a cage vertex to the model surface.
    pub scaled_distance_max: f64,
    /// Sampled, scaled: the farthest point of the cage surface (faces, not only vertices) from
    /// the model. At most `hausdorff_error` below the true value. `None` unless asked for
    /// (`--hausdorff`, `VerifyParams::hausdorff`), or where the surfaces could not be sampled.
    pub cage_to_model: Option<f64>,
    /// Sampled, scaled: the farthest point of the model from the cage surface; as
    /// `cage_to_model`.
    pub model_to_cage: Option<f64>,
    /// The larger of `cage_to_model` and `model_to_cage`: the two-sided Hausdorff distance.
    pub hausdorff: Option<f64>,
    /// How far below the true values the sampled figures can be, scaled (about 0.0058).
    pub hausdorff_error: f64,
    /// `vol(cage) / vol(model)`, or `None` when the model is not a closed oriented surface.
    pub volume_ratio: Option<f64>,
    /// Why `volume_ratio` is `None` (a flat model, a point cloud, an open or unoriented
    /// surface); `None` when it is given.
    pub volume_ratio_reason: Option<String>,
    /// A thin model's slab (ours): its thickness and its room on both sides, measured where
    /// the model is thinner than one cell of the default grid ([`Slab`]); `None` otherwise.
    pub slab: Option<Slab>,
    /// Genus of the cage, summed over its components ([`Mesh::genus`], ours).
    pub cage_genus: usize,
    /// Genus of the model, summed over its pieces ([`Mesh::genus`]: open and non-manifold
    /// models are cut into manifold pieces and their holes capped); `None` for a point cloud.
    pub model_genus: Option<usize>,
    /// Bridged gaps (ours, DESIGN "Metrics"): the fraction of the model's gap points (outside
    /// the model, at least g from it, the model within L on two nearly opposite sides) that
    /// lie inside the cage; 0 leaves every gap between the parts open, 1 fills them all.
    /// `None` when the model has no gap point (a convex model) or no triangles. See
    /// [`gaps`].
    pub bridged_gaps: Option<f64>,
    /// How many gap points the estimate of `bridged_gaps` counted (of [`gaps::BOX_POINTS`]
    /// points in the model's bounding box).
    pub gap_points: usize,
}

/// The cage of a thin model measured as a slab (ours): the model is thinner than one cell of the
/// default grid in one direction only, or flat (its initial box's shortest edge under the
/// longest over [`crate::stages::voxel::DEFAULT_RESOLUTION`], its middle edge not, as
/// [`crate::stages::voxel::is_slab`] says; a plane, a disk, a sheet, a cloth), so its cage
/// is a slab around its footprint and its volume ratio is not a measure of tightness. Lengths in
/// model units, along the normal of the model's initial box (its shortest axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Slab {
    /// All the model's points lie on one plane: its thickness is at most 1e-9 of its length
    /// (a plane, a disk, a single triangle), against a thin sheet.
    pub flat: bool,
    /// The model's extent along the normal: 0 for a flat model (to within rounding).
    pub model_thickness: f64,
    /// The cage's extent along the normal.
    pub thickness: f64,
    /// How far the cage reaches beyond the model on the side the normal points away from, and
    /// on the side it points to: the room below and above it.
    pub below: f64,
    /// See `below`.
    pub above: f64,
    /// The smallest distance from a model vertex to the cage surface, faces included: how near
    /// the slab's sides come to the model.
    pub clearance: f64,
}

/// [`Slab`] of `cage` around `model`, or `None` when the model is not thinner than one cell of
/// the default grid (or has no initial box).
pub(crate) fn slab(cage: &Mesh, model: &Mesh) -> Option<Slab> {
    let frame = crate::stages::voxel::initial_box_or_slab(model).ok()?;
    let extents = [0, 1, 2].map(|k| frame.hi[k] - frame.lo[k]);
    let [length, _, model_thickness] = extents;
    let cell = length / crate::stages::voxel::DEFAULT_RESOLUTION as f64;
    if !crate::stages::voxel::is_slab(extents, cell) {
        return None;
    }
    let normal = frame.axes[2];
    let along = cage
        .positions()
        .iter()
        .map(|&p| glam::DVec3::from_array(p).dot(normal));
    let (lo, hi) = along.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| {
        (lo.min(d), hi.max(d))
    });
    let clearance = crate::ffi::bridge::distances_to_surface(
        cage.flat_positions(),
        cage.flat_triangles(),
        model.flat_positions(),
    )
    .ok()?
    .into_iter()
    .fold(f64::INFINITY, f64::min);
    Some(Slab {
        flat: model_thickness <= 1e-9 * length,
        model_thickness,
        thickness: hi - lo,
        below: frame.lo[2] - lo,
        above: hi - frame.hi[2],
        clearance,
    })
}

/// Why a model has no volume ratio: flat, a point cloud, or not a closed oriented surface.
fn no_volume_ratio(model: &Mesh, slab: Option<&Slab>) -> String {
    match slab {
        _ if model.is_point_cloud() => "a point cloud bounds no volume".to_string(),
        Some(s) if s.flat => {
            "the model is flat (all its points on one plane): it bounds no volume; see slab"
                .to_string()
        }
        Some(s) => format!(
            "the model is a thin sheet (thickness {:.3e}) that is not a closed oriented surface: it bounds no volume; see slab",
            s.model_thickness
        ),
        None => "the model is not a closed oriented surface: it bounds no volume".to_string(),
    }
}

/// `vol(cage) / vol(model)` (ours, not in Table 1), or `None` when the model is not a closed
/// oriented surface with volume.
pub fn volume_ratio(cage: &Mesh, model: &Mesh) -> Option<f64> {
    model_volume(model).map(|v| cage.signed_volume() / v)
}

/// The model's volume, or `None` when it is not a closed oriented surface with volume: what
/// [`volume_ratio`] divides by.
pub(crate) fn model_volume(model: &Mesh) -> Option<f64> {
    // Only the edges matter here: the manifold walk of `topology` would be wasted on a dense
    // model.
    let edges = edge_topology(model);
    let volume = model.signed_volume().abs();
    (edges.closed && edges.oriented && volume > 0.0).then_some(volume)
}

/// Sample spacing of the Hausdorff distances, as a fraction of the diagonal: every surface point
/// is within 0.0058 diagonals of a sample.
pub(crate) const HAUSDORFF_SPACING: f64 = 0.01;

/// Computes the metrics (4, Table 1) from the cage, the model, the number of leaf OBBs, the
/// distance of each cage vertex to the model (model units, one per cage vertex), the diagonal
/// of the initial box (model units), whether to sample the Hausdorff distances, and what makes
/// a gap point (the model's gap points are found here, on two threads).
pub fn measure(
    cage: &Mesh,
    model: &Mesh,
    obbs: usize,
    distances: &[f64],
    diagonal: f64,
    with_hausdorff: bool,
    gaps: &GapParams,
) -> Metrics {
    let genus = model.genus();
    let points = gap_points(model, gaps, 2);
    figures(
        cage,
        model,
        genus,
        model_volume(model),
        obbs,
        distances,
        diagonal,
        with_hausdorff,
        &points,
    )
}

/// [`measure`] against the model of a run, whose genus is computed once for all the cages of a
/// voxelization and whose volume and gap points the pipeline finds beside the union.
pub(crate) fn measure_in(
    cage: &Mesh,
    model: &ModelContext,
    obbs: usize,
    distances: &[f64],
    with_hausdorff: bool,
) -> Metrics {
    figures(
        cage,
        model.mesh,
        model.genus,
        model.volume,
        obbs,
        distances,
        model.diagonal,
        with_hausdorff,
        &model.gaps,
    )
}

/// [`measure`], given the model's genus ([`Mesh::genus`]), volume ([`model_volume`]) and gap
/// points ([`gap_points`]).
#[allow(clippy::too_many_arguments)]
fn figures(
    cage: &Mesh,
    model: &Mesh,
    model_genus: Option<usize>,
    model_volume: Option<f64>,
    obbs: usize,
    distances: &[f64],
    diagonal: f64,
    with_hausdorff: bool,
    gaps: &GapPoints,
) -> Metrics {
    let scaled: Vec<f64> = distances.iter().map(|d| d / diagonal).collect();
    let slab = slab(cage, model);
    let sampled = if with_hausdorff {
        hausdorff(cage, model, HAUSDORFF_SPACING * diagonal).ok()
    } else {
        None
    };
    Metrics {
        model_vertices: model.positions().len(),
        model_triangles: model.triangles().len(),
        cage_vertices: cage.positions().len(),
        cage_triangles: cage.triangles().len(),
        obbs,
        scaled_distance_min: scaled.iter().cloned().fold(f64::INFINITY, f64::min),
        scaled_distance_mean: scaled.iter().sum::<f64>() / scaled.len().max(1) as f64,
        scaled_distance_max: scaled.iter().cloned().fold(0.0, f64::max),
        cage_to_model: sampled.map(|h| h.a_to_b / diagonal),
        model_to_cage: sampled.map(|h| h.b_to_a / diagonal),
        hausdorff: sampled.map(|h| h.distance() / diagonal),
        hausdorff_error: error_bound(HAUSDORFF_SPACING),
        volume_ratio: model_volume.map(|v| cage.signed_volume() / v),
        volume_ratio_reason: model_volume
            .is_none()
            .then(|| no_volume_ratio(model, slab.as_ref())),
        slab,
        cage_genus: cage.genus().unwrap_or(0),
        model_genus,
        bridged_gaps: gaps.bridged(cage),
        gap_points: gaps.points.len(),
    }
}
