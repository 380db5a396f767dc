//! Holes cut into a closed model, for the open-model test (`tests/open.rs`) and the example that
//! writes and measures the cut horse (`examples/cut.rs`): the horse with the 11 holes of
//! [`HORSE_HOLES`], a quarter of its triangles gone.

use obbcage::mesh::Mesh;

/// Where the horse is cut, each hole the triangles whose centroid is within [`HORSE_RADIUS`]
/// of a vertex (the cut horse's voxel is 0.023 at the default resolution, so a hole is about 8
/// voxels across): the ears and the muzzle (its head is at -z), the four hooves (y minimum),
/// the tail's tip (+z), and both flanks, the back and the belly of its barrel. A quarter of the
/// triangles go, in 11 boundary loops.
pub const HORSE_HOLES: [[f64; 3]; 11] = [
    [-0.0508, 0.4163, -0.4595],
    [-0.1925, 0.1990, -0.5000],
    [-0.0245, -0.4163, -0.2352],
    [-0.0410, -0.4145, 0.4477],
    [0.1565, -0.4130, -0.0689],
    [0.1578, -0.4083, 0.3366],
    [-0.0126, -0.3248, 0.5000],
    [0.2290, 0.0661, 0.2585],
    [-0.0705, 0.0229, 0.2764],
    [0.1090, 0.2049, 0.2321],
    [0.0603, -0.1028, 0.0096],
];

/// How far from each of [`HORSE_HOLES`] a triangle's centroid must be to stay, in the horse's
/// units.
pub const HORSE_RADIUS: f64 = 0.095;

/// The holes of [`HORSE_HOLES`] with indices `indices`, each with its radius, for [`cut`].
pub fn horse_holes(indices: impl IntoIterator<Item = usize>) -> Vec<([f64; 3], f64)> {
    indices
        .into_iter()
        .map(|i| (HORSE_HOLES[i], HORSE_RADIUS))
        .collect()
}

/// Every hole of [`HORSE_HOLES`], each with its radius, for [`cut`].
pub fn all_horse_holes() -> Vec<([f64; 3], f64)> {
    horse_holes(0..HORSE_HOLES.len())
}

/// `mesh` without the triangles whose centroid lies within a hole (a centre and a radius), and
/// without the vertices no triangle uses any more.
pub fn cut(mesh: &Mesh, holes: &[([f64; 3], f64)]) -> Mesh {
    let p = mesh.positions();
    let near = |q: [f64; 3]| {
        holes
            .iter()
            .any(|(c, r)| (0..3).map(|k| (q[k] - c[k]).powi(2)).sum::<f64>() < r * r)
    };
    let kept: Vec<[u32; 3]> = mesh
        .triangles()
        .iter()
        .copied()
        .filter(|t| {
            let c = [0, 1, 2].map(|k| t.iter().map(|&v| p[v as usize][k]).sum::<f64>() / 3.0);
            !near(c)
        })
        .collect();
    let mut new_index = vec![u32::MAX; p.len()];
    let mut positions = Vec::new();
    for t in &kept {
        for &v in t {
            if new_index[v as usize] == u32::MAX {
                new_index[v as usize] = positions.len() as u32;
                positions.push(p[v as usize]);
            }
        }
    }
    let triangles = kept
        .iter()
        .map(|t| t.map(|v| new_index[v as usize]))
        .collect();
    Mesh::new(positions, triangles).unwrap()
}
