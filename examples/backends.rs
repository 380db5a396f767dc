//! The pipeline with another union plugged in (`obbcage::pipeline::Backends`): each model of
//! the examples' list runs through the default pipeline (CGAL's Nef union) and through the same
//! pipeline with CGAL's corefinement union in its place (`obbcage::corefine::CorefineUnion`),
//! with the same repairs, exact verification and metrics. Prints a table and, with
//! `--json FILE`, writes the rows as JSON.
//!
//! ```text
//! cargo run --release --example backends [-- --runs 3 --models DIR --only NAME --json FILE]
//! ```
//!
//! A union that fails, or a cage that fails verification, is a status in its row: the run goes
//! on with the next model. Times are medians over `--runs` (default 1), in seconds.

use obbcage::corefine::CorefineUnion;
use obbcage::mesh::Mesh;
use obbcage::pipeline::{Backends, Voxelized};
use obbcage::{Cage, CageParams, Error};
use obbcage_support::catalogue;
use obbcage_support::examples::{median, Options};
use serde::Serialize;
use std::sync::Arc;

/// One model through one pipeline.
#[derive(Debug, Serialize)]
struct Row {
    model: String,
    /// The union's name ([`obbcage::pipeline::Union::name`]).
    union: String,
    /// `ok`, `unverified` (the last cage failed its checks) or `failed: why`.
    status: String,
    verified: bool,
    vertices: Option<usize>,
    volume_ratio: Option<f64>,
    min_angle_deg: Option<f64>,
    union_seconds: Option<f64>,
    total_seconds: Option<f64>,
}

fn main() {
    let mut json = None;
    let options = Options::parse(
        1,
        "--runs N, --models DIR, --only NAME, --json FILE",
        |flag, value| {
            let known = flag == "--json";
            if known {
                json = Some(value);
            }
            known
        },
    );
    let params = CageParams::default();
    let pipelines = [
        Backends::default(),
        Backends::with_union(Arc::new(CorefineUnion)),
    ];
    println!(
        "median of {} runs; times in seconds; the same pipeline and checks, two unions",
        options.runs
    );
    println!(
        "{:<22} {:<14} {:<12} {:>4} {:>6} {:>6} {:>6} {:>8} {:>8}",
        "model", "union", "status", "ok", "cageV", "vol", "angle", "union s", "total s"
    );
    let mut rows = Vec::new();
    for name in catalogue::examples()
        .into_iter()
        .filter(|n| options.selected(n))
    {
        let Some(model) = options.load(name) else {
            continue;
        };
        let voxelized = match Voxelized::new(&model, &params.voxel) {
            Ok(v) => v,
            Err(e) => {
                println!("{name:<22} cannot voxelize: {e}");
                continue;
            }
        };
        for backends in &pipelines {
            let row = run(name, &voxelized, &params, backends, options.runs);
            print_row(&row);
            rows.push(row);
        }
    }
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&rows).expect("rows serialize");
        std::fs::write(&path, text + "\n").unwrap_or_else(|e| panic!("{path}: {e}"));
        println!("wrote {path}");
    }
}

/// `runs` cages of the model voxelized in `voxelized` with `backends`: the last cage's figures,
/// the median times.
fn run(
    name: &str,
    voxelized: &Voxelized,
    params: &CageParams,
    backends: &Backends,
    runs: usize,
) -> Row {
    let (mut union, mut total, mut last) = (Vec::new(), Vec::new(), None);
    let mut status = "ok".to_string();
    for _ in 0..runs {
        let cage = match voxelized.cage_with(params, backends) {
            Ok(cage) => cage,
            Err(Error::Unverified { cage, .. }) => {
                status = "unverified".into();
                *cage
            }
            Err(e) => {
                status = format!("failed: {e}");
                last = None;
                break;
            }
        };
        union.push(cage.timings.union);
        total.push(cage.timings.total);
        last = Some(cage);
    }
    let figures = last.as_ref();
    Row {
        model: name.to_string(),
        union: backends.union.name().to_string(),
        status,
        verified: figures.is_some_and(|c| c.verification.passed()),
        vertices: figures.map(|c| c.mesh.positions().len()),
        volume_ratio: figures.and_then(|c| c.metrics.volume_ratio),
        min_angle_deg: figures.map(|c: &Cage| min_angle_deg(&c.mesh)),
        union_seconds: figures.map(|_| median(union)),
        total_seconds: figures.map(|_| median(total)),
    }
}

fn print_row(r: &Row) {
    let number = |x: Option<f64>, digits: usize| match x {
        Some(x) => format!("{x:.digits$}"),
        None => "-".into(),
    };
    let status: String = r.status.chars().take(60).collect();
    println!(
        "{:<22} {:<14} {:<12} {:>4} {:>6} {:>6} {:>6} {:>8} {:>8}",
        r.model,
        r.union,
        status,
        if r.verified { "yes" } else { "NO" },
        r.vertices.map_or("-".into(), |v| v.to_string()),
        number(r.volume_ratio, 2),
        number(r.min_angle_deg, 1),
        number(r.union_seconds, 3),
        number(r.total_seconds, 3),
    );
}

/// The smallest angle of any triangle of `mesh`, in degrees.
fn min_angle_deg(mesh: &Mesh) -> f64 {
    let p = mesh.positions();
    let at = |i: u32| glam::DVec3::from_array(p[i as usize]);
    mesh.triangles()
        .iter()
        .flat_map(|t| {
            (0..3).map(move |k| {
                let (a, b, c) = (at(t[k]), at(t[(k + 1) % 3]), at(t[(k + 2) % 3]));
                (b - a).angle_between(c - a).to_degrees()
            })
        })
        .fold(f64::INFINITY, f64::min)
}
