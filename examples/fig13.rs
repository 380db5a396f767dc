//! The paper's Fig. 13 (3.6): the voxel cage of Ref. [12] (the outer surface of the model's
//! voxels, `obbcage::voxel_cage`) at a coarse and a fine resolution, beside our cage.
//!
//! ```text
//! cargo run --release --example fig13 [-- --models DIR --only NAME --resolutions 16,64
//!                                         --pictures DIR]
//! ```
//!
//! The paper's claim: on the dino, a coarse voxel cage does not separate the legs, and a fine one
//! needs hundreds of vertices. Distances are scaled by the diagonal of the initial box (the
//! vertices' distances to the model, as in Table 1); vol = vol(cage) / vol(model), or "open".
//! Every cage goes through the exact verification. With `--pictures DIR`, each cage is drawn
//! over the model into `NAME.voxelN.png` and `NAME.ours.png` there (900 x 340, front, side, top).

use obbcage::preview::{self, PreviewParams};
use obbcage::stages::metrics::measure;
use obbcage::stages::voxel::VoxelSize;
use obbcage::voxel_cage::voxel_cage;
use obbcage::{generate_cage, CageParams, Mesh, VoxelParams};
use std::path::PathBuf;
use std::time::Instant;

use obbcage_support::examples::Options;

fn row(
    name: &str,
    cage: &Mesh,
    model: &Mesh,
    distances: &[f64],
    diagonal: f64,
    seconds: f64,
    ok: bool,
) {
    let m = measure(
        cage,
        model,
        0,
        distances,
        diagonal,
        false,
        &Default::default(),
    );
    println!(
        "{:<22} {:>7} {:>7} {:>8.4} {:>8.4} {:>6} {:>8.2} {:>8}",
        name,
        m.cage_vertices,
        m.cage_triangles,
        m.scaled_distance_mean,
        m.scaled_distance_max,
        m.volume_ratio.map_or("open".into(), |r| format!("{r:.2}")),
        seconds,
        if ok { "yes" } else { "NO" }
    );
}

fn picture(dir: &Option<PathBuf>, file: String, model: &Mesh, cage: &Mesh) {
    let Some(dir) = dir else { return };
    let params = PreviewParams {
        width: 900,
        height: 340,
        ..PreviewParams::default()
    };
    match preview::render(model, &[], cage, &params) {
        Ok(image) => {
            let path = dir.join(file);
            if let Err(e) = obbcage::io::write_atomic(&path, &image.encode_png()) {
                println!("  (picture not written: {e})");
            }
        }
        Err(e) => println!("  (no picture: {e})"),
    }
}

fn main() {
    let mut resolutions = vec![16u32, 64];
    let mut pictures = None;
    let mut options = Options::parse(
        1,
        "--models DIR, --only NAME, --resolutions A,B, --pictures DIR",
        |flag, value| match flag {
            "--resolutions" => {
                resolutions = value
                    .split(',')
                    .map(|r| r.trim().parse().expect("--resolutions 16,64"))
                    .collect();
                true
            }
            "--pictures" => {
                pictures = Some(PathBuf::from(value));
                true
            }
            _ => false,
        },
    );
    if options.only.is_none() {
        options.only = Some("dino.off".into());
    }
    let files: Vec<&str> = obbcage_support::catalogue::examples()
        .into_iter()
        .chain(["dino.off"])
        .filter(|f| options.selected(f))
        .collect();
    println!(
        "{:<22} {:>7} {:>7} {:>8} {:>8} {:>6} {:>8} {:>8}",
        "cage", "V", "F", "mean", "max", "vol", "time (s)", "verified"
    );
    for file in files {
        let Some(model) = options.load(file) else {
            continue;
        };
        let stem = file.split('.').next().unwrap_or(file);
        println!("{file}: {} vertices", model.positions().len());
        for &n in &resolutions {
            let params = VoxelParams {
                size: VoxelSize::Resolution(n),
                ..VoxelParams::default()
            };
            let t = Instant::now();
            match voxel_cage(&model, &params) {
                Ok(c) => {
                    row(
                        &format!("  voxels, {n} cells"),
                        &c.mesh,
                        &model,
                        &c.verification.vertex_distances,
                        c.initial_box_diagonal,
                        t.elapsed().as_secs_f64(),
                        c.verification.passed(),
                    );
                    picture(&pictures, format!("{stem}.voxel{n}.png"), &model, &c.mesh);
                }
                Err(e) => println!("  voxels, {n} cells: no cage: {e}"),
            }
        }
        let t = Instant::now();
        match generate_cage(&model, &CageParams::default()) {
            Ok(c) => {
                row(
                    "  ours (default)",
                    &c.mesh,
                    &model,
                    &c.verification.vertex_distances,
                    c.info.initial_box_diagonal,
                    t.elapsed().as_secs_f64(),
                    c.verification.passed(),
                );
                picture(&pictures, format!("{stem}.ours.png"), &model, &c.mesh);
            }
            Err(e) => println!("  ours: no cage: {e}"),
        }
    }
}
