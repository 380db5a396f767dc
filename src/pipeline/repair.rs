//! Improve and verify until verified (ours: the paper has no verification step): a cage that
//! fails its exact checks is united again without the merges, then with every solid grown a
//! little, up to `params.repair.attempts` times.

use super::recipe::Stages;
use super::RepairParams;
use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::improve::ImproveReport;
use crate::stages::merge::{self, Solid};
use crate::stages::model::ModelContext;
use crate::stages::tree::ObbTree;
use crate::stages::union::Shell;
use crate::stages::verify::Verification;

/// The improved cage of the last attempt, verified unless every repair failed, with the
/// solids it was united from.
pub(super) struct Repaired {
    pub(super) mesh: Mesh,
    pub(super) solids: Vec<Solid>,
    pub(super) verification: Verification,
    /// The improvement's report, when it ran.
    pub(super) improve: Option<ImproveReport>,
    /// Connected solid parts of the union.
    pub(super) solid_parts: usize,
    /// Inner voids of the union whose walls were dropped.
    pub(super) voids_dropped: usize,
    /// Unions redone after a failed verification.
    pub(super) repairs: usize,
}

/// The cage of `shell`, the union of `solids` (the boxes of `tree`), improved and verified;
/// on failure, the solids repaired ([`repaired`]), united again, and so on.
pub(super) fn until_verified(
    s: &mut Stages,
    model: &ModelContext,
    tree: &ObbTree,
    mut solids: Vec<Solid>,
    shell: Shell,
) -> Result<Repaired, Error> {
    let mut first = Some(shell);
    let mut repairs = 0;
    loop {
        // 2.4 again after a repair.
        let shell = match first.take() {
            Some(shell) => shell,
            None => s.union(&solids)?,
        };
        // 2.5: split caps, collapse needles, flip at high valence, and our additions.
        let (mesh, improve) = s.improve(model, &shell)?;
        // Ours: check the rounded cage exactly; on failure undo the merges, then grow.
        let verification = s.verify(model, &mesh)?;
        if verification.passed() || repairs == s.params.repair.attempts {
            return Ok(Repaired {
                mesh,
                solids,
                verification,
                improve,
                solid_parts: shell.solid_volumes,
                voids_dropped: shell.voids_dropped,
                repairs,
            });
        }
        repairs += 1;
        solids = repaired(solids, tree, &s.params.repair);
    }
}

/// The solids of the next attempt after a failed verification: without the merges if there
/// were any (the fillers stay), else every solid grown by `params.growth`.
fn repaired(mut solids: Vec<Solid>, tree: &ObbTree, params: &RepairParams) -> Vec<Solid> {
    if solids.iter().any(|s| s.leaves.len() > 1) {
        let fillers = solids.into_iter().filter(|s| s.leaves.is_empty());
        return merge::unmerged(tree).into_iter().chain(fillers).collect();
    }
    for s in &mut solids {
        s.shape = s.shape.scaled(1.0 + params.growth);
    }
    solids
}
