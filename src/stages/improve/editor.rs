//! The C++ cage editor behind a safe handle: each call is one guarded operation, one round of
//! the shrink flow or a measure. The editor decides nothing; [`super`] runs the schedule and
//! [`super::shrink`] the rounds and the keep rules.

use super::Quality;
use crate::ffi::{bridge, Interrupt};
use crate::mesh::Mesh;
use std::marker::PhantomData;

/// A cage being improved against a model surface that outlives it (`'m`).
pub(crate) struct Editor<'m> {
    cpp: cxx::UniquePtr<bridge::CageEditor>,
    model: PhantomData<&'m bridge::Model>,
}

/// A copy of an editor's cage and counts, to go back to.
pub(crate) struct Snapshot(cxx::UniquePtr<bridge::CageSnapshot>);

/// What CGAL or OpenMesh threw.
fn thrown(e: cxx::Exception) -> String {
    e.what().to_string()
}

impl<'m> Editor<'m> {
    /// An editor of `cage`, guarded against `model` and its probes. `corner_of`: per cage
    /// vertex, the solid it is a corner of; two corners of one solid are never merged.
    pub(crate) fn new(
        cage: &Mesh,
        corner_of: &[Option<usize>],
        model: &'m bridge::Model,
        params: &bridge::EditorParams,
    ) -> Result<Editor<'m>, String> {
        let corner: Vec<i32> = corner_of
            .iter()
            .map(|c| c.map_or(-1, |c| c as i32))
            .collect();
        let cpp = bridge::cage_editor(
            cage.flat_positions(),
            cage.flat_triangles(),
            &corner,
            model,
            params,
        )
        .map_err(thrown)?;
        Ok(Editor {
            cpp,
            model: PhantomData,
        })
    }

    fn pinned(&mut self) -> std::pin::Pin<&mut bridge::CageEditor> {
        self.cpp.pin_mut()
    }

    /// Runs one operation (not `Shrink`: see [`Editor::shrink_round`]). This call and the
    /// rounds below stop at the C++'s next check once `interrupt` is cancelled (an error).
    pub(crate) fn run(
        &mut self,
        step: bridge::ImproveStep,
        interrupt: &Interrupt,
    ) -> Result<(), String> {
        self.pinned().run(step, interrupt).map_err(thrown)
    }

    /// One round of the shrink flow.
    pub(crate) fn shrink_round(
        &mut self,
        round: &bridge::RoundParams,
        interrupt: &Interrupt,
    ) -> Result<(), String> {
        self.pinned().shrink_round(round, interrupt).map_err(thrown)
    }

    /// One round of the shrink flow, with `steps` run on `other` beside its collapses (on the
    /// helper thread where there is one).
    pub(crate) fn shrink_round_beside(
        &mut self,
        round: &bridge::RoundParams,
        other: &mut Editor<'m>,
        steps: &[bridge::ImproveStep],
        interrupt: &Interrupt,
    ) -> Result<(), String> {
        self.pinned()
            .shrink_round_beside(round, other.pinned(), steps, interrupt)
            .map_err(thrown)
    }

    /// An editor of a copy of this cage and its counts, with a guard of its own and no helper
    /// thread.
    pub(crate) fn fresh_copy(&self) -> Result<Editor<'m>, String> {
        Ok(Editor {
            cpp: self.cpp.fresh_copy().map_err(thrown)?,
            model: PhantomData,
        })
    }

    /// The cage and counts as they are.
    pub(crate) fn snapshot(&self) -> Result<Snapshot, String> {
        self.cpp.snapshot().map(Snapshot).map_err(thrown)
    }

    /// Back to `snapshot`, of this editor or of one of its copies.
    pub(crate) fn restore(&mut self, snapshot: &Snapshot) -> Result<(), String> {
        self.pinned().restore(&snapshot.0).map_err(thrown)
    }

    /// The volume the cage encloses.
    pub(crate) fn volume(&self) -> Result<f64, String> {
        self.cpp.volume().map_err(thrown)
    }

    /// The cage's triangle quality, by the editor's thresholds.
    pub(crate) fn quality(&self) -> Result<Quality, String> {
        self.cpp
            .quality()
            .map(|q| Quality::from(&q))
            .map_err(thrown)
    }

    /// The cage's vertex count.
    pub(crate) fn vertex_count(&self) -> Result<u32, String> {
        self.cpp.vertex_count().map_err(thrown)
    }

    /// What was done so far.
    pub(crate) fn counts(&self) -> Result<bridge::EditCounts, String> {
        self.cpp.counts().map_err(thrown)
    }

    /// The cage as it is.
    pub(crate) fn mesh(&self) -> Result<Mesh, String> {
        let out = self.cpp.export_mesh().map_err(thrown)?;
        Mesh::from_flat(&out.positions, &out.triangles).map_err(|e| e.to_string())
    }
}
