//! Cuts holes into a closed model, as the open-model test (`tests/open.rs`) does, for
//! docs/inputs.md, "Open models": the horse with the 11 holes of
//! `obbcage_support::holes::HORSE_HOLES`, a quarter of its triangles gone.
//!
//!     cargo run --release --example cut -- models/horse.off horse.cut.off
//!
//! With `--measure` it writes nothing and prints docs/inputs.md's figures (about a minute):
//! the cages of the closed and the cut horse and of the open shark, with the fill and without;
//! the horse cut at each group of holes alone; and the cut horse against the closed one over a
//! range of resolutions, which shows how far the pipeline's own spread moves the comparison.
//!
//!     cargo run --release --example cut -- --measure

use obbcage::io;
use obbcage::mesh::Mesh;
use obbcage::stages::voxel::holes;
use obbcage::{generate_cage, Cage, CageParams, VoxelSize};
use obbcage_support::holes::{all_horse_holes, cut, horse_holes};
use std::path::PathBuf;

/// The horse's holes by where they are, indices into `HORSE_HOLES`.
const GROUPS: [(&str, &[usize]); 5] = [
    ("head (ears, muzzle)", &[0, 1]),
    ("hooves", &[2, 3, 4, 5]),
    ("tail", &[6]),
    ("barrel", &[7, 8, 9, 10]),
    ("head, hooves, tail", &[0, 1, 2, 3, 4, 5, 6]),
];

type Error = Box<dyn std::error::Error>;

fn verified(mesh: &Mesh, params: &CageParams) -> Result<Cage, Error> {
    let cage = generate_cage(mesh, params)?;
    if !cage.verification.passed() {
        return Err(format!("verification failed: {:?}", cage.verification.failures()).into());
    }
    Ok(cage)
}

/// The volume `mesh` bounds once its boundary loops are closed by their fill
/// ([`holes::fill`]), each loop's triangles turned against the mesh's own along the loop.
fn closed_volume(mesh: &Mesh) -> f64 {
    let directed: std::collections::HashSet<(u32, u32)> = mesh
        .triangles()
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
        .collect();
    let mut volume = mesh.signed_volume();
    for l in holes::boundary_loops(mesh) {
        let n = l.vertices.len();
        let fill: f64 = holes::fill(mesh, std::slice::from_ref(&l))
            .iter()
            .map(|t| t[0].dot(t[1].cross(t[2])) / 6.0)
            .sum();
        // The loop runs along the mesh's triangles: the fill must run against them.
        let along = directed.contains(&(l.vertices[0], l.vertices[1 % n]));
        volume += if along { -fill } else { fill };
    }
    volume
}

/// `mesh` with its boundary loops closed by their fill, as a mesh: what a user who closed the
/// holes by hand the same way would give the pipeline.
fn closed_by_fill(mesh: &Mesh) -> Result<Mesh, Error> {
    let index: std::collections::HashMap<[u64; 3], u32> = mesh
        .positions()
        .iter()
        .enumerate()
        .map(|(i, p)| (p.map(f64::to_bits), i as u32))
        .collect();
    let mut triangles = mesh.triangles().to_vec();
    for t in holes::fill(mesh, &holes::boundary_loops(mesh)) {
        triangles.push(t.map(|q| index[&q.to_array().map(f64::to_bits)]));
    }
    Ok(Mesh::new(mesh.positions().to_vec(), triangles)?)
}

/// Prints docs/inputs.md's figures (see the module documentation).
fn measure() -> Result<(), Error> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models");
    let horse = io::read_mesh(&root.join("horse.off"))?;
    let shark = io::read_mesh(&root.join("shark_b.off"))?;
    let open = cut(&horse, &all_horse_holes());
    let filled = CageParams::default();
    let mut as_given = filled.clone();
    as_given.voxel.fill_holes = false;
    let closed = verified(&horse, &filled)?;
    let v0 = closed.mesh.signed_volume();
    let (m0, m1) = (horse.signed_volume(), closed_volume(&open));
    println!(
        "model volume: the horse {m0:.5}, the cut horse closed by its fill {m1:.5} ({:+.1}%)\n",
        100.0 * (m1 / m0 - 1.0)
    );
    println!(
        "| model | loops | inner voxels | cage V | OBBs | cage volume | against the closed horse |"
    );
    println!("|---|---|---|---|---|---|---|");
    let row = |name: &str, c: &Cage, against: Option<f64>| {
        println!(
            "| {name} | {} | {} | {} | {} | {:.4e} | {} |",
            c.info.holes.boundary_loops,
            c.info.inner_voxels,
            c.mesh.positions().len(),
            c.tree.leaves.len(),
            c.mesh.signed_volume(),
            against.map_or(String::new(), |v| format!(
                "{:+.1}%",
                100.0 * (c.mesh.signed_volume() / v - 1.0)
            ))
        )
    };
    row("horse.off (closed)", &closed, None);
    row(
        "horse cut, filled (default)",
        &verified(&open, &filled)?,
        Some(v0),
    );
    row(
        "horse cut, `--no-fill-holes`",
        &verified(&open, &as_given)?,
        Some(v0),
    );
    row(
        "shark_b.off, filled (default)",
        &verified(&shark, &filled)?,
        None,
    );
    row(
        "shark_b.off, `--no-fill-holes`",
        &verified(&shark, &as_given)?,
        None,
    );
    let sealed = closed_by_fill(&shark)?;
    row(
        "shark_b.off closed by its fill, as a mesh",
        &verified(&sealed, &filled)?,
        None,
    );

    println!("\n| holes cut | triangles gone | filled, against the closed horse | not filled |");
    println!("|---|---|---|---|");
    for (name, group) in GROUPS {
        let open = cut(&horse, &horse_holes(group.iter().copied()));
        let gone = 1.0 - open.triangles().len() as f64 / horse.triangles().len() as f64;
        let off = |p: &CageParams| -> Result<String, Error> {
            let v = verified(&open, p)?.mesh.signed_volume();
            Ok(format!("{:+.1}%", 100.0 * (v / v0 - 1.0)))
        };
        println!(
            "| {name} | {:.1}% | {} | {} |",
            100.0 * gone,
            off(&filled)?,
            off(&as_given)?
        );
    }

    println!(
        "\n| resolution | closed horse's cage | cut horse's cage, filled | against the closed |"
    );
    println!("|---|---|---|---|");
    let mut offs = Vec::new();
    for r in [40, 42, 44, 46, 47, 48, 49, 50, 52, 54, 56] {
        let mut p = filled.clone();
        p.voxel.size = VoxelSize::Resolution(r);
        let (a, b) = (verified(&horse, &p)?, verified(&open, &p)?);
        let (va, vb) = (a.mesh.signed_volume(), b.mesh.signed_volume());
        offs.push(vb / va - 1.0);
        println!(
            "| {r} | {va:.5} | {vb:.5} | {:+.1}% |",
            100.0 * (vb / va - 1.0)
        );
    }
    offs.sort_by(f64::total_cmp);
    println!(
        "median {:+.1}%, from {:+.1}% to {:+.1}%",
        100.0 * offs[offs.len() / 2],
        100.0 * offs[0],
        100.0 * offs[offs.len() - 1]
    );
    Ok(())
}

fn main() -> Result<(), Error> {
    if std::env::args().nth(1).as_deref() == Some("--measure") {
        return measure();
    }
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let input = args.next().unwrap_or_else(|| "models/horse.off".into());
    let output = args.next().unwrap_or_else(|| "horse.cut.off".into());
    let model = io::read_mesh(&input)?;
    let open = cut(&model, &all_horse_holes());
    io::write_mesh(&output, &open)?;
    println!(
        "{}: {} of {} triangles kept",
        output.display(),
        open.triangles().len(),
        model.triangles().len()
    );
    Ok(())
}
