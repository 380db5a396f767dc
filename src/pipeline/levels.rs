//! Hierarchical cages (3.5, Fig. 12): one cage per level, all from one voxelization.

use super::{CageParams, Voxelized};
use crate::error::Error;
use crate::mesh::Mesh;
use crate::pipeline::Cage;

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
///
/// With `execution.threads` 2 or more and several levels, two levels are made at once, each on
/// its own thread with a one-thread flow (ours): the cages are the same, byte for byte, since
/// the flow's moves do not depend on its threads, and the octopus's two levels of Fig. 12 take
/// about the time of the slower one instead of the sum.
pub fn generate_levels<'m>(
    model: &'m Mesh,
    params: &CageParams,
    levels: &[(f64, f64)],
) -> Result<Levels<'m>, Error> {
    let per_level: Vec<CageParams> = levels.iter().map(|&l| params.with_level(l)).collect();
    for p in &per_level {
        p.validate()?;
    }
    let voxelized = Voxelized::new_on(model, &params.voxel, params.execution.threads)?;
    let cages = if per_level.len() > 1 && params.execution.threads >= 2 {
        side_by_side(&voxelized, &per_level)
    } else {
        per_level.iter().map(|p| voxelized.cage(p)).collect()
    };
    Ok(Levels { voxelized, cages })
}

/// Each level's cage from `voxelized`, two at a time: two threads take the levels in order,
/// each the next one left, each level's flow on one thread.
fn side_by_side(voxelized: &Voxelized, per_level: &[CageParams]) -> Vec<Result<Cage, Error>> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    // The levels one thread made, by index.
    let take_levels = || {
        let mut made = Vec::new();
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(params) = per_level.get(k) else {
                return made;
            };
            let mut one = params.clone();
            one.execution.threads = 1;
            made.push((k, voxelized.cage(&one)));
        }
    };
    let mut made: Vec<(usize, Result<Cage, Error>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..2).map(|_| scope.spawn(take_levels)).collect();
        // A level that panicked panics here, with its own message, as it would in turn.
        workers
            .into_iter()
            .flat_map(|w| {
                w.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    made.sort_by_key(|&(k, _)| k);
    made.into_iter().map(|(_, cage)| cage).collect()
}
