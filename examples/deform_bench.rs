//! Speed and size of deformation weights (release build, this machine): bind (Green and mean
//! value coordinates) on all cores with rayon against one thread, applying a pose, the weights'
//! bytes per model vertex, and the accuracy cost of `f32` storage.
//!
//! ```text
//! cargo run --release --example deform_bench [-- --runs 5 --models DIR --only NAME --big 0]
//! ```
//!
//! Per model: our cage (`CageParams::default()`, not timed), then the median over the runs of
//! each time. The errors are the largest distance of a posed model's vertex from its exact
//! place, over the model's bounding-box diagonal: at rest, under a rotation with uniform scale
//! and translation of the cage (`simil.`), under an affine map (mean value coordinates only),
//! and the similarity with `f32` weights. `--big 1` (the default) adds the horse
//! subdivided three times (1-to-4 midpoint splits: 1.27M vertices) in its own cage, bound once
//! per kind (f32 and f64).

use glam::{DQuat, DVec3};
use obbcage::mesh::Mesh;
use obbcage::{generate_cage, CageParams, Coordinates, DeformParams, Precision, Weights};
use std::time::Instant;

use obbcage_support::examples::{median, Options};

/// The models of the figures (19-21): Homer, the horse, the octopus, and the catalogue's
/// armadillo.
const MODELS: &[&str] = &["homer.off", "horse.off", "octopus.off", "armadillo.obj"];

/// A rotation about an oblique axis, scale 1.3, and a translation.
fn similarity(p: DVec3) -> DVec3 {
    DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.7) * p * 1.3
        + DVec3::new(0.3, -0.2, 0.1)
}

/// A shear, a non-uniform scale and a translation (mean value coordinates follow it exactly).
fn affine(p: DVec3) -> DVec3 {
    glam::DMat3::from_cols_array(&[1.2, 0.3, -0.1, 0.5, 0.8, 0.2, 0.0, -0.4, 2.0]) * p
        + DVec3::new(0.1, 0.2, 0.3)
}

fn mapped(mesh: &Mesh, f: impl Fn(DVec3) -> DVec3) -> Mesh {
    mesh.map_positions(|p| f(p.into()).to_array())
        .expect("finite")
}

fn diagonal(mesh: &Mesh) -> f64 {
    let (lo, hi) = mesh.positions().iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p.into()), hi.max(p.into())),
    );
    (hi - lo).length()
}

/// The largest distance between matching vertices, over `scale`.
fn max_error(a: &Mesh, b: &Mesh, scale: f64) -> f64 {
    a.positions()
        .iter()
        .zip(b.positions())
        .map(|(p, q)| (DVec3::from(*p) - DVec3::from(*q)).length())
        .fold(0.0, f64::max)
        / scale
}

/// Midpoint subdivision: every triangle into four.
fn subdivide(mesh: &Mesh) -> Mesh {
    let mut positions = mesh.positions().to_vec();
    let mut midpoint = std::collections::HashMap::new();
    let mut triangles = Vec::with_capacity(mesh.triangles().len() * 4);
    for t in mesh.triangles() {
        let m: [u32; 3] = std::array::from_fn(|l| {
            let (a, b) = (t[l], t[(l + 1) % 3]);
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (positions[a as usize], positions[b as usize]);
                positions.push(std::array::from_fn(|k| 0.5 * (p[k] + q[k])));
                positions.len() as u32 - 1
            })
        });
        triangles.extend([
            [t[0], m[0], m[2]],
            [t[1], m[1], m[0]],
            [t[2], m[2], m[1]],
            m,
        ]);
    }
    Mesh::new(positions, triangles).expect("valid")
}

fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let out = f();
    (out, t.elapsed().as_secs_f64())
}

fn params(coordinates: Coordinates, precision: Precision) -> DeformParams {
    DeformParams {
        coordinates,
        precision,
    }
}

fn main() {
    let mut big = true;
    let options = Options::parse(
        5,
        "--runs N, --models DIR, --only NAME, --big 0|1",
        |f, v| (f == "--big").then(|| big = v != "0").is_some(),
    );
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool");
    println!(
        "median of {} runs; {} rayon threads; errors over the model's diagonal",
        options.runs,
        rayon::current_num_threads()
    );
    println!(
        "{:<14} {:>7} {:>5} {:>5} {:>6} {:>9} {:>9} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8}",
        "model",
        "V",
        "cageV",
        "cageF",
        "coords",
        "bind 1th",
        "bind all",
        "apply",
        "B/vertex",
        "rest",
        "simil.",
        "affine",
        "f32 sim"
    );
    for name in MODELS.iter().filter(|n| options.selected(n)) {
        let Some(model) = options.load(name) else {
            continue;
        };
        let cage = match generate_cage(&model, &CageParams::default()) {
            Ok(c) => c.mesh,
            Err(e) => {
                println!("{name:<14} no cage: {e}");
                continue;
            }
        };
        let posed_cage = mapped(&cage, similarity);
        let want = mapped(&model, similarity);
        let scale = diagonal(&model);
        for coordinates in [Coordinates::Green, Coordinates::MeanValue] {
            let p64 = params(coordinates, Precision::F64);
            let (mut single, mut all, mut apply) = (vec![], vec![], vec![]);
            let mut weights = None;
            for _ in 0..options.runs {
                single.push(time(|| one_thread.install(|| Weights::bind(&model, &cage, &p64))).1);
                let (w, t) = time(|| Weights::bind(&model, &cage, &p64));
                all.push(t);
                let w = w.expect("binds");
                apply.push(time(|| w.apply(&posed_cage).expect("applies")).1);
                weights = Some(w);
            }
            let w = weights.expect("at least one run");
            let err64 = max_error(&w.apply(&posed_cage).unwrap(), &want, scale);
            let rest = max_error(&w.apply(&cage).unwrap(), &model, scale);
            let affine_error = match coordinates {
                Coordinates::MeanValue => format!(
                    "{:.1e}",
                    max_error(
                        &w.apply(&mapped(&cage, affine)).unwrap(),
                        &mapped(&model, affine),
                        scale
                    )
                ),
                Coordinates::Green => "-".into(),
            };
            let w32 = Weights::bind(&model, &cage, &params(coordinates, Precision::F32)).unwrap();
            let err32 = max_error(&w32.apply(&posed_cage).unwrap(), &want, scale);
            println!(
                "{:<14} {:>7} {:>5} {:>5} {:>6} {:>8.3}s {:>8.3}s {:>6.1}ms {:>9} {:>8.1e} {:>8.1e} {:>8} {:>8.1e}",
                name,
                model.positions().len(),
                cage.positions().len(),
                cage.triangles().len(),
                coordinates.name(),
                median(single),
                median(all),
                1e3 * median(apply),
                w.bytes_per_vertex(),
                rest,
                err64,
                affine_error,
                err32
            );
        }
    }
    if big {
        let Some(horse) = options.load("horse.off") else {
            return;
        };
        let cage = generate_cage(&horse, &CageParams::default())
            .expect("a horse cage")
            .mesh;
        let model = subdivide(&subdivide(&subdivide(&horse)));
        let posed_cage = mapped(&cage, similarity);
        let want = mapped(&model, similarity);
        let scale = diagonal(&model);
        for coordinates in [Coordinates::Green, Coordinates::MeanValue] {
            for precision in [Precision::F32, Precision::F64] {
                let (w, bind) =
                    time(|| Weights::bind(&model, &cage, &params(coordinates, precision)));
                let w = w.expect("binds");
                let (posed, apply) = time(|| w.apply(&posed_cage).expect("applies"));
                println!(
                    "{:<14} {:>7} {:>5} {:>5} {:>6} {:>9} {:>8.3}s {:>6.1}ms {:>9} {:>8} {:>8.1e} ({precision:?}, one run, {:.0} MiB)",
                    "horse x64",
                    model.positions().len(),
                    cage.positions().len(),
                    cage.triangles().len(),
                    coordinates.name(),
                    "",
                    bind,
                    1e3 * apply,
                    w.bytes_per_vertex(),
                    "",
                    max_error(&posed, &want, scale),
                    (w.bytes_per_vertex() * w.model_vertices()) as f64 / (1 << 20) as f64
                );
            }
        }
    }
}
