//! The baseline of the paper's Fig. 13 (3.6): the cage of Ref. \[12\], the outer surface of the
//! model's voxels. Every solid voxel (feature or inner, 2.1) becomes part of one solid, whose
//! outer shell is the cage: it follows the model as closely as the grid does, so a coarse grid
//! fuses nearby parts and a fine one needs many vertices. The paper shows both on the dino;
//! `examples/fig13.rs` measures them beside our cages.
//!
//! The solid goes through the same exact union as the boxes ([`union_solids`]): the voxels of
//! each grid row are joined into one box per run of solid cells, and each box is grown by a
//! hundredth of a voxel, so that voxels that meet only along an edge or at a corner overlap and
//! the shell is a 2-manifold, and the model, which touches its feature voxels' closed cubes, is
//! strictly inside.

use crate::error::Error;
use crate::mesh::Mesh;
use crate::obb::Obb;
use crate::stages::merge::Shape;
use crate::stages::union::union_solids;
use crate::stages::verify::{verify, Verification};
use crate::stages::voxel::{voxelize, VoxelKind, VoxelParams, Voxels};

/// Each run's box grows by this fraction of a voxel on every side.
const GROWTH: f64 = 0.01;

/// A voxel cage and what it is made of.
#[derive(Debug, Clone)]
pub struct VoxelCage {
    /// The outer shell of the solid voxels, grown a hair.
    pub mesh: Mesh,
    /// The exact checks of the cage against the model.
    pub verification: Verification,
    /// Edge of a voxel, in model units.
    pub voxel_size: f64,
    /// Solid (feature and inner) voxels.
    pub solid_voxels: usize,
    /// Boxes (runs of solid voxels along the grid's first axis) that went into the union.
    pub runs: usize,
    /// Diagonal of the initial box, in model units: the scale of the scaled distances.
    pub initial_box_diagonal: f64,
}

/// The voxel cage of `model` at the voxel size of `params` (Fig. 13's baseline), verified.
pub fn voxel_cage(model: &Mesh, params: &VoxelParams) -> Result<VoxelCage, Error> {
    let voxels = voxelize(model, params)?;
    let runs = runs(&voxels);
    let shell = union_solids(&runs, 1)?;
    let verification = verify(&shell.mesh, model)?;
    Ok(VoxelCage {
        mesh: shell.mesh,
        verification,
        voxel_size: voxels.size,
        solid_voxels: voxels.feature_count + voxels.inner_count,
        runs: runs.len(),
        initial_box_diagonal: voxels.initial_box.diagonal(),
    })
}

/// One grown box per run of solid cells along the grid's first axis.
fn runs(voxels: &Voxels) -> Vec<Shape> {
    let [nx, ny, nz] = voxels.dims;
    let s = voxels.size;
    let base = voxels.axes.map(|a| voxels.origin.dot(a));
    let solid = |i, j, k| voxels.kinds[voxels.index([i, j, k])] != VoxelKind::Outer;
    let mut out = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            let mut i = 0;
            while i < nx {
                if !solid(i, j, k) {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < nx && solid(i, j, k) {
                    i += 1;
                }
                let (lo, hi) = ([start, j, k], [i, j + 1, k + 1]);
                out.push(Shape::Box(Obb {
                    axes: voxels.axes,
                    lo: [0, 1, 2].map(|a| base[a] + (lo[a] as f64 - GROWTH) * s),
                    hi: [0, 1, 2].map(|a| base[a] + (hi[a] as f64 + GROWTH) * s),
                }));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::voxel::VoxelSize;
    use crate::testshapes::boxes;

    #[test]
    fn a_finer_grid_gives_a_tighter_voxel_cage() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let at = |n| {
            let params = VoxelParams {
                size: VoxelSize::Resolution(n),
                ..VoxelParams::default()
            };
            let cage = voxel_cage(&model, &params).unwrap();
            assert!(
                cage.verification.passed(),
                "{:?}",
                cage.verification.failures()
            );
            assert!(cage.runs > 1 && cage.runs <= cage.solid_voxels);
            cage
        };
        let (coarse, fine) = (at(7), at(29));
        // The L's volume is 10: the voxel solid holds it, with up to a layer of voxels around.
        let (vc, vf) = (coarse.mesh.signed_volume(), fine.mesh.signed_volume());
        assert!(10.0 < vf && vf < vc, "volumes: fine {vf}, coarse {vc}");
    }
}
