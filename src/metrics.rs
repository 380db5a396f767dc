//! Cage metrics (paper 4, Table 1): counts, scaled distances, volume ratio.

use crate::mesh::Mesh;
use crate::verify::topology;
use serde::Serialize;

/// Figures measured on a verified cage.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    pub model_vertices: usize,
    pub model_triangles: usize,
    pub cage_vertices: usize,
    pub cage_triangles: usize,
    /// Leaf OBBs of the tree.
    pub obbs: usize,
    /// Distances of the cage vertices to the model surface, divided by the diagonal of the
    /// initial box (the paper's "scaled distance", Table 1; its "Ave." and "Max" headings are
    /// swapped, so compare our max with its middle column and our mean with its last).
    pub scaled_distance_min: f64,
    pub scaled_distance_mean: f64,
    pub scaled_distance_max: f64,
    /// `vol(cage) / vol(model)`, or `None` when the model is not a closed oriented surface.
    pub volume_ratio: Option<f64>,
}

/// `vol(cage) / vol(model)`, or `None` when the model is not a closed oriented surface with
/// volume.
pub fn volume_ratio(cage: &Mesh, model: &Mesh) -> Option<f64> {
    let (closed, oriented, _) = topology(model);
    let model_volume = model.signed_volume().abs();
    (closed && oriented && model_volume > 0.0).then(|| cage.signed_volume() / model_volume)
}

/// Computes the metrics from the cage, the model, the cage-vertex distances and the diagonal.
pub fn measure(
    cage: &Mesh,
    model: &Mesh,
    obbs: usize,
    distances: &[f64],
    diagonal: f64,
) -> Metrics {
    let scaled: Vec<f64> = distances.iter().map(|d| d / diagonal).collect();
    Metrics {
        model_vertices: model.positions().len(),
        model_triangles: model.triangles().len(),
        cage_vertices: cage.positions().len(),
        cage_triangles: cage.triangles().len(),
        obbs,
        scaled_distance_min: scaled.iter().cloned().fold(f64::INFINITY, f64::min),
        scaled_distance_mean: scaled.iter().sum::<f64>() / scaled.len().max(1) as f64,
        scaled_distance_max: scaled.iter().cloned().fold(0.0, f64::max),
        volume_ratio: volume_ratio(cage, model),
    }
}
