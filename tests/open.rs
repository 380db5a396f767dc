//! Open models (paper 2.1, 3.7): a closed catalogue model with holes cut into it gets nearly the
//! cage of the closed one, once its boundary loops are filled for the voxelization.

use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::{generate_cage, Cage, CageParams};
use std::path::PathBuf;

fn model(name: &str) -> Mesh {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(name);
    read_mesh(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// `mesh` without the triangles whose centroid lies within a hole (a centre and a radius), and
/// without the vertices no triangle uses any more.
fn cut(mesh: &Mesh, holes: &[([f64; 3], f64)]) -> Mesh {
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
    let triangles = kept.iter().map(|t| t.map(|v| new_index[v as usize])).collect();
    Mesh::new(positions, triangles).unwrap()
}

fn verified(mesh: &Mesh, params: &CageParams, what: &str) -> Cage {
    let cage = generate_cage(mesh, params).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        cage.verification.passed(),
        "{what}: {:?}",
        cage.verification.failures()
    );
    cage
}

/// Where the horse is cut, each hole the triangles whose centroid is within 0.095 of a vertex
/// (a voxel is 0.0208 at the default 48 cells along its length of 1, so a hole is about nine
/// voxels across): the ears and the muzzle (its head is at -z), the four hooves (y minimum),
/// the tail's tip (+z), and both flanks, the back and the belly of its barrel. A quarter of the
/// triangles go, in 11 boundary loops.
const HORSE_HOLES: [[f64; 3]; 11] = [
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

#[test]
fn a_horse_cut_open_gets_nearly_the_closed_horses_cage() {
    let closed = model("horse.off");
    let holes: Vec<([f64; 3], f64)> = HORSE_HOLES.iter().map(|&c| (c, 0.095)).collect();
    let open = cut(&closed, &holes);
    let gone = 1.0 - open.triangles().len() as f64 / closed.triangles().len() as f64;
    assert!((0.24..0.26).contains(&gone), "{gone} of the triangles cut");
    let params = CageParams::default();
    let whole = verified(&closed, &params, "closed horse");
    let filled = verified(&open, &params, "cut horse");
    let mut as_given = params.clone();
    as_given.voxel.fill_holes = false;
    let leaky = verified(&open, &as_given, "cut horse, not filled");
    let h = &filled.info.holes;
    assert_eq!(whole.info.holes, Default::default(), "the closed horse has no hole");
    assert_eq!((h.boundary_loops, h.filled), (11, true), "{h:?}");
    assert_eq!(h.filled_triangles, h.boundary_edges);
    assert!(!leaky.info.holes.filled && leaky.info.holes.boundary_loops == 11);
    // The volume of each cage against the closed horse's: measured -6.1% filled, -32.3% not.
    let v = whole.mesh.signed_volume();
    let off = |c: &Cage| c.mesh.signed_volume() / v - 1.0;
    let (f, l) = (off(&filled), off(&leaky));
    assert!(f.abs() < 0.08, "filled: {:+.2}% of the closed horse's cage", 100.0 * f);
    assert!(l < -0.25, "not filled: {:+.2}%: the inside no longer leaks?", 100.0 * l);
    assert!(filled.info.inner_voxels > 10 * leaky.info.inner_voxels.max(1));
}

#[test]
fn a_closed_model_is_not_touched() {
    // No loop (the dino is closed, with two non-manifold edges): the fill on or off gives the
    // same cage, to the bit.
    let closed = model("dino.off");
    let mut off = CageParams::default();
    off.voxel.fill_holes = false;
    let (a, b) = (
        verified(&closed, &CageParams::default(), "dino"),
        verified(&closed, &off, "dino, fill off"),
    );
    assert_eq!(a.mesh, b.mesh);
    assert_eq!(a.info.holes.boundary_loops, 0);
}

#[test]
fn the_open_shark_gets_an_inside() {
    // The shark's holes leak the flood fill: as given it has no inner voxel at all. Filled, it
    // has; its cage has fewer boxes (9 against 20) and is looser by volume (README, "Open
    // models"), and `fill_holes: false` still gives the cage of before.
    let shark = model("shark_b.off");
    let filled = verified(&shark, &CageParams::default(), "shark");
    let mut off = CageParams::default();
    off.voxel.fill_holes = false;
    let leaky = verified(&shark, &off, "shark, fill off");
    let h = &filled.info.holes;
    assert!(h.filled && h.boundary_loops > 10, "{h:?}");
    assert_eq!(leaky.info.inner_voxels, 0);
    assert!(filled.info.inner_voxels > 200, "{}", filled.info.inner_voxels);
}
