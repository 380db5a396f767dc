//! Parts far apart: models made of unit icospheres, caged on one grid (the paper's way, and
//! ours before) and on one grid per cluster of parts (ours, the default), with the median
//! end-to-end time of `generate_cage` over the runs (release build, this machine).
//!
//! ```text
//! cargo run --release --example parts [-- --runs 5 --only NAME --preview DIR]
//! ```
//!
//! Rows: two spheres 600 apart (centres), 100 spheres on a 10 x 10 grid 10 apart, 100 spheres
//! in 33 clumps of three overlapping ones and a loner, and two spheres at gaps of 0.5, 1, 2
//! and 8 diameters, either side of the clustering rule's gap of 1. `--preview DIR` writes each
//! clustered cage's picture to DIR/NAME.png.

use obbcage::preview::{render_cage, PreviewParams};
use obbcage::stages::voxel::parts::Parts;
use obbcage::{generate_cage, CageParams, Mesh};
use obbcage_support::examples::{median, Options};
use obbcage_support::spheres;
use std::path::PathBuf;
use std::time::Instant;

/// The models of the table, by name.
fn models() -> Vec<(String, Mesh)> {
    let grid: Vec<[f64; 3]> = (0..100)
        .map(|i| [(i % 10) as f64 * 10.0, (i / 10) as f64 * 10.0, 0.0])
        .collect();
    let clumps: Vec<[f64; 3]> = (0..100)
        .map(|i| {
            let k = (i / 3) as f64;
            [
                (k % 6.0) * 9.0 + (i % 3) as f64 * 1.9,
                (k / 6.0).floor() * 11.0 + k * 0.7,
                k * 0.3,
            ]
        })
        .collect();
    let mut out = vec![
        (
            "two-600".to_string(),
            spheres::spheres(&[[0.0; 3], [600.0, 0.0, 0.0]], 1.0, 3),
        ),
        ("grid-100".to_string(), spheres::spheres(&grid, 1.0, 2)),
        ("clumps-100".to_string(), spheres::spheres(&clumps, 1.0, 2)),
    ];
    for gap in [0.5, 1.0, 2.0, 8.0] {
        let d = 2.0 + 2.0 * gap;
        out.push((
            format!("two-gap-{gap}"),
            spheres::spheres(&[[0.0; 3], [d, 0.0, 0.0]], 1.0, 3),
        ));
    }
    out
}

fn main() {
    let mut preview: Option<PathBuf> = None;
    let options = Options::parse(5, "--runs N --only NAME --preview DIR", |flag, value| {
        match flag {
            "--preview" => preview = Some(value.into()),
            _ => return false,
        }
        true
    });
    let mut one = CageParams::default();
    one.voxel.parts = Parts::OneGrid;
    let clustered = CageParams::default();
    println!(
        "{:<14} {:>5} | {:>8} {:>8} {:>9} | {:>8} {:>6} {:>8} {:>9} {:>10}",
        "model",
        "parts",
        "one: V",
        "ratio",
        "median s",
        "clusters",
        "V",
        "ratio",
        "median s",
        "components"
    );
    for (name, model) in models() {
        if !options.selected(&name) {
            continue;
        }
        let mut row = format!(
            "{name:<14} {:>5} |",
            obbcage::stages::voxel::parts::parts(&model).len()
        );
        for (k, params) in [&one, &clustered].into_iter().enumerate() {
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..options.runs {
                let t = Instant::now();
                let cage = generate_cage(&model, params);
                times.push(t.elapsed().as_secs_f64());
                last = Some(cage);
            }
            let cage = match last.expect("at least one run") {
                Ok(cage) => cage,
                Err(e) => {
                    row.push_str(&format!(" failed: {e} |"));
                    continue;
                }
            };
            assert!(cage.verification.passed(), "{name}: unverified");
            let ratio = cage.metrics.volume_ratio.unwrap_or(f64::NAN);
            if k == 0 {
                row.push_str(&format!(
                    " {:>8} {:>8.3} {:>9.3} |",
                    cage.metrics.cage_vertices,
                    ratio,
                    median(times)
                ));
            } else {
                let clusters = cage.info.parts.as_ref().map_or(1, |p| p.clusters.len());
                let roots = cage.mesh.vertex_components();
                let mut c: Vec<u32> = cage
                    .mesh
                    .triangles()
                    .iter()
                    .map(|t| roots[t[0] as usize])
                    .collect();
                c.sort_unstable();
                c.dedup();
                row.push_str(&format!(
                    " {:>8} {:>6} {:>8.3} {:>9.3} {:>10}",
                    clusters,
                    cage.metrics.cage_vertices,
                    ratio,
                    median(times),
                    c.len()
                ));
                if let Some(dir) = &preview {
                    let image = render_cage(&model, &cage, &PreviewParams::default())
                        .expect("a preview of a verified cage");
                    image
                        .write_png(&dir.join(format!("{name}.png")))
                        .expect("the preview is written");
                }
            }
        }
        println!("{row}");
    }
}
