//! Tiny hand-made shapes whose answers are obvious, for unit tests.

use crate::mesh::Mesh;
use crate::obb::Obb;
use crate::stages::merge::HEX_TRIANGLES;
use crate::stages::voxel::{voxelize, VoxelParams, VoxelSize, Voxels};
use glam::DVec3;

/// The axis-aligned box from `lo` to `hi` as an [`Obb`].
pub fn aabb(lo: [f64; 3], hi: [f64; 3]) -> Obb {
    Obb {
        axes: [DVec3::X, DVec3::Y, DVec3::Z],
        lo,
        hi,
    }
}

/// Closed axis-aligned box from `lo` to `hi`, 8 vertices and 12 outward triangles.
pub fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> Mesh {
    let positions = (0..8)
        .map(|i| std::array::from_fn(|k| if i >> k & 1 == 1 { hi[k] } else { lo[k] }))
        .collect();
    let triangles = HEX_TRIANGLES.iter().map(|t| t.map(|i| i as u32)).collect();
    Mesh::new(positions, triangles).expect("a valid box")
}

/// Several closed boxes in one mesh (they may overlap: a solid given as a union of parts).
pub fn boxes(parts: &[([f64; 3], [f64; 3])]) -> Mesh {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for &(lo, hi) in parts {
        let b = cuboid(lo, hi);
        let base = positions.len() as u32;
        positions.extend_from_slice(b.positions());
        triangles.extend(b.triangles().iter().map(|t| t.map(|i| i + base)));
    }
    Mesh::new(positions, triangles).expect("valid boxes")
}

/// `model` voxelized at `resolution` cells along its longest side, and its vertices: what the
/// tree takes (as `pipeline::Grid::new` makes them).
pub fn voxelized(model: &Mesh, resolution: u32) -> (Voxels, Vec<DVec3>) {
    let params = VoxelParams {
        size: VoxelSize::Resolution(resolution),
        ..Default::default()
    };
    let voxels = voxelize(model, &params).unwrap();
    let vertices = model
        .positions()
        .iter()
        .map(|&p| DVec3::from_array(p))
        .collect();
    (voxels, vertices)
}
