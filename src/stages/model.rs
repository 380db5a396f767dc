//! The model as the stages after the union see it ([`ModelContext`]), built once per run and
//! passed to each of them.

use crate::mesh::Mesh;
use crate::pipeline::Cancel;
use crate::stages::metrics;
use crate::stages::metrics::gaps::{gap_points_until, GapParams, GapPoints};
use crate::stages::verify::{ModelSurface, VerifyError};

/// The model with what the improvement, the verification and the metrics need of it: its
/// surface in CGAL's AABB tree with the inside test's probes, its volume, its genus and the
/// diagonal of its initial box. Built once for a run (on a second thread beside the union, in
/// the pipeline), so that no attempt of the repair loop builds them again.
pub(crate) struct ModelContext<'m> {
    /// The model (the whole model, or a cluster of its parts).
    pub(crate) mesh: &'m Mesh,
    /// Its surface as the exact checks see it, with the inside test's probes.
    pub(crate) surface: ModelSurface,
    /// Its volume ([`metrics::model_volume`]), `None` when it has none.
    pub(crate) volume: Option<f64>,
    /// Its genus ([`Mesh::genus`]), computed once for every cage of a voxelization.
    pub(crate) genus: Option<usize>,
    /// Diagonal of its initial box, in model units: the scale of the scaled distances and of
    /// every parameter given as a fraction of the diagonal.
    pub(crate) diagonal: f64,
    /// Its gap points ([`gap_points`]), for the bridged gaps of each cage; none when not
    /// asked for.
    pub(crate) gaps: GapPoints,
}

impl<'m> ModelContext<'m> {
    /// The context of `mesh`, given its genus and diagonal, with its gap points when `gaps`
    /// says what makes one (none once `cancel` is set: the run is stopping); an error says what
    /// CGAL threw. With `threads` 2 or more, the
    /// surface's two search structures and the volume with the gap points are made at once,
    /// on up to three threads (the same context with any count).
    pub(crate) fn new(
        mesh: &'m Mesh,
        genus: Option<usize>,
        diagonal: f64,
        threads: u32,
        gaps: Option<&GapParams>,
        cancel: Option<&Cancel>,
    ) -> Result<ModelContext<'m>, VerifyError> {
        let stop = || cancel.is_some_and(Cancel::is_cancelled);
        let volume_and_gaps = || {
            let points =
                gaps.map_or_else(GapPoints::default, |g| gap_points_until(mesh, g, 1, &stop));
            (metrics::model_volume(mesh), points)
        };
        let surface = || {
            ModelSurface::new(mesh, threads).map_err(|e| VerifyError::Cgal(e.what().to_string()))
        };
        let (surface, (volume, gaps)) = if threads >= 2 {
            std::thread::scope(|scope| {
                let volume = std::thread::Builder::new()
                    .spawn_scoped(scope, volume_and_gaps)
                    .ok();
                let surface = surface();
                let volume = match volume {
                    Some(v) => v.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                    None => volume_and_gaps(),
                };
                (surface, volume)
            })
        } else {
            (surface(), volume_and_gaps())
        };
        Ok(ModelContext {
            mesh,
            surface: surface?,
            volume,
            genus,
            diagonal,
            gaps,
        })
    }
}
