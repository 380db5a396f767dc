//! Models made of spheres, for the tests and examples on parts far apart: an icosphere, and
//! several of them in one mesh (their vertices and triangles one after the other).

use obbcage::Mesh;
use std::collections::HashMap;

/// The unit icosahedron's 12 vertices (before normalizing) and 20 outward triangles.
fn icosahedron() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let positions = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let triangles = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    (positions, triangles)
}

/// A closed outward sphere around `center` of `radius`: the icosahedron with every triangle
/// cut in four `subdivisions` times (20 * 4^subdivisions triangles), vertices on the sphere.
pub fn icosphere(center: [f64; 3], radius: f64, subdivisions: u32) -> Mesh {
    let (mut positions, mut triangles) = icosahedron();
    for _ in 0..subdivisions {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(4 * triangles.len());
        for t in &triangles {
            let mut mid = |a: u32, b: u32| {
                *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (p, q) = (positions[a as usize], positions[b as usize]);
                    positions.push(std::array::from_fn(|k| 0.5 * (p[k] + q[k])));
                    positions.len() as u32 - 1
                })
            };
            let (ab, bc, ca) = (mid(t[0], t[1]), mid(t[1], t[2]), mid(t[2], t[0]));
            next.extend([[t[0], ab, ca], [t[1], bc, ab], [t[2], ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    let positions = positions
        .iter()
        .map(|p| {
            let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            std::array::from_fn(|k| center[k] + radius * p[k] / n)
        })
        .collect();
    Mesh::new(positions, triangles).expect("a valid sphere")
}

/// Several meshes as one: the vertices and triangles of each, in the order given.
pub fn joined(parts: &[Mesh]) -> Mesh {
    let (mut positions, mut triangles) = (Vec::new(), Vec::new());
    for part in parts {
        let base = positions.len() as u32;
        positions.extend_from_slice(part.positions());
        triangles.extend(part.triangles().iter().map(|t| t.map(|i| i + base)));
    }
    Mesh::new(positions, triangles).expect("valid parts")
}

/// Unit spheres (`subdivisions` as in [`icosphere`]) at the given centres, as one mesh.
pub fn spheres(centres: &[[f64; 3]], radius: f64, subdivisions: u32) -> Mesh {
    let parts: Vec<Mesh> = centres
        .iter()
        .map(|&c| icosphere(c, radius, subdivisions))
        .collect();
    joined(&parts)
}
