//! Cage tightness against the vertex budget: our cage with and without the shrink flow, and
//! CGAL's alpha wrap at a matched vertex count, for N = 50 to 400 vertices (release build).
//!
//! ```text
//! cargo run --release --example budget [-- --runs 1 --models DIR --only NAME --out docs/budget.png]
//! ```
//!
//! For Homer, the armadillo and the octopus and each budget N in 50, 75, 100, 150, 200, 300 and
//! 400 (all [ours]: the paper has no vertex budget):
//! - `ours`: `CageParams::default()` with `improve.min_vertices = improve.max_vertices = N`
//!   (the default method, with the shrink flow);
//! - `before`: the same with `improve.tightening` without the shrink flow (`Tightening::without_shrink`), the method of the release before the
//!   shrink flow (what `obbcage generate --no-shrink` gives);
//! - `wrap`: CGAL's 3D alpha wrap (`wrap::wrap_to_vertex_count`, offset = alpha / 30) with alpha
//!   searched until its vertex count is within 5% of N (16 wraps at most; a `*` after the count
//!   marks a budget where no alpha got that close, the closest wrap is then used).
//!
//! Each row gives, per method, the vertex count reached (`V`), the volume ratio vol(cage) /
//! vol(model) (`vol`), the smallest triangle angle in degrees (`ang`: ours from the improvement's
//! report, the wrap's measured on its mesh), whether the result passes the exact checks of
//! `verify::verify` (`ok`), and the time in seconds (`s`). Times are medians of `--runs`
//! (default 1) on a machine shared with other jobs, so they are noisy: read them as orders of
//! magnitude. Ours includes the whole pipeline and the exact verification; the wrap's is one
//! wrap at the matched alpha, without the search.
//!
//! The picture (`--out`, default `docs/budget.png`) has one panel per model: volume ratio
//! against the vertex count reached, one polyline with markers per method.

use obbcage::mesh::Mesh;
use obbcage::stages::metrics::volume_ratio;
use obbcage::stages::verify::verify;
use obbcage::wrap::{alpha_wrap, wrap_to_vertex_count, MatchParams};
use obbcage::{generate_cage, CageParams, Error};
use std::path::PathBuf;
use std::time::Instant;

use obbcage_support::examples::{median, Options};

use obbcage_support::plot::{self, Axes, Canvas, Marker, Series};

/// The models plotted, with their panel titles.
const PLOTTED: &[(&str, &str)] = &[
    ("homer.off", "homer"),
    ("armadillo.obj", "armadillo"),
    ("octopus.off", "octopus"),
];

/// The vertex budgets N (ours).
const BUDGETS: &[u32] = &[50, 75, 100, 150, 200, 300, 400];

/// The methods, in table and legend order: label, colour, marker.
const METHODS: [(&str, [u8; 3], Marker); 3] = [
    ("ours (shrink)", [31, 100, 200], Marker::Disc),
    ("before (no shrink)", [230, 120, 10], Marker::Square),
    ("alpha wrap", [40, 150, 50], Marker::Triangle),
];

/// One method's result at one budget.
struct Point {
    vertices: usize,
    volume: Option<f64>,
    min_angle: f64,
    verified: bool,
    seconds: f64,
    /// False for a wrap whose count missed the tolerance.
    matched: bool,
}

/// Smallest angle of any triangle of `mesh`, in degrees (180 for a mesh without triangles).
fn min_angle_deg(mesh: &Mesh) -> f64 {
    let p = mesh.positions();
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let angle = |u: [f64; 3], v: [f64; 3]| {
        let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let cross = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let sin = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
        sin.atan2(dot).to_degrees()
    };
    let mut smallest = 180.0f64;
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| p[i as usize]);
        smallest = smallest
            .min(angle(sub(b, a), sub(c, a)))
            .min(angle(sub(c, b), sub(a, b)))
            .min(angle(sub(a, c), sub(b, c)));
    }
    smallest
}

/// Our cage at budget `n`, with or without the shrink flow; `None` (and a printed line) when
/// the pipeline gives no cage at all.
fn ours(model: &Mesh, n: u32, shrink: bool, runs: usize) -> Option<Point> {
    let mut params = CageParams::default();
    params.improve.min_vertices = Some(n);
    params.improve.max_vertices = Some(n);
    if !shrink {
        params.improve.tightening = params.improve.tightening.clone().without_shrink();
    }
    let mut times = Vec::new();
    let mut kept: Option<obbcage::Cage> = None;
    for _ in 0..runs {
        let t = Instant::now();
        let result = generate_cage(model, &params);
        times.push(t.elapsed().as_secs_f64());
        let cage = match result {
            Ok(c) => c,
            Err(Error::Unverified { cage, .. }) => *cage,
            Err(e) => {
                println!("  N = {n}, shrink {shrink}: no cage: {e}");
                return None;
            }
        };
        if let Some(k) = &kept {
            assert_eq!(k.mesh, cage.mesh, "the same input gives the same cage");
        }
        kept = Some(cage);
    }
    let cage = kept.expect("at least one run");
    let min_angle = cage
        .info
        .improve
        .as_ref()
        .map_or_else(|| min_angle_deg(&cage.mesh), |r| r.after.min_angle_deg);
    Some(Point {
        vertices: cage.mesh.positions().len(),
        volume: cage.metrics.volume_ratio,
        min_angle,
        verified: cage.verification.passed(),
        seconds: median(times),
        matched: true,
    })
}

/// The alpha wrap with about `n` vertices; `None` (and a printed line) when CGAL gives none.
fn wrap(model: &Mesh, n: u32, runs: usize) -> Option<Point> {
    let search = MatchParams {
        tolerance: 0.05,
        tries: 16,
        ..MatchParams::default()
    };
    let matched = match wrap_to_vertex_count(model, n as usize, &search) {
        Ok(m) => m,
        Err(e) => {
            println!("  N = {n}: no alpha wrap: {e}");
            return None;
        }
    };
    let mut times = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        let w = alpha_wrap(model, matched.alpha, matched.offset).expect("wrapped before");
        times.push(t.elapsed().as_secs_f64());
        assert_eq!(w, matched.mesh, "the alpha wrap is deterministic");
    }
    let mesh = &matched.mesh;
    Some(Point {
        vertices: mesh.positions().len(),
        volume: volume_ratio(mesh, model),
        min_angle: min_angle_deg(mesh),
        verified: verify(mesh, model).is_ok_and(|v| v.passed()),
        seconds: median(times),
        matched: matched.within_tolerance,
    })
}

fn main() {
    let mut out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/budget.png");
    let options = Options::parse(
        1,
        "--runs N, --models DIR, --only NAME, --out FILE.png",
        |flag, value| {
            let known = flag == "--out";
            if known {
                out = PathBuf::from(value);
            }
            known
        },
    );
    if let Err(e) = obbcage::preview::check_png_path(&out) {
        eprintln!("error: --out {}: {e}", out.display());
        std::process::exit(2);
    }
    let runs = options.runs;
    println!(
        "ours = defaults with min = max vertices = N; before = the same with the shrink flow off \
         (--no-shrink); wrap = CGAL alpha wrap within 5% of N vertices (offset = alpha/30). \
         Seconds: median of {runs} run(s) on a shared machine."
    );
    let mut panels = Vec::new();
    for &(file, title) in PLOTTED.iter().filter(|(f, _)| options.selected(f)) {
        let Some(model) = options.load(file) else {
            continue;
        };
        println!("\n{file}");
        print!("{:>4}", "");
        for (label, ..) in METHODS {
            print!(" | {label:<29}");
        }
        print!("\n{:>4}", "N");
        for _ in METHODS {
            print!(
                " | {:>5} {:>5} {:>5} {:<3} {:>7}",
                "V", "vol", "ang", "ok", "s"
            );
        }
        println!();
        let mut series: Vec<Series> = METHODS
            .iter()
            .map(|&(label, colour, marker)| Series {
                label: label.to_string(),
                colour,
                marker,
                points: Vec::new(),
            })
            .collect();
        for &n in BUDGETS {
            let results = [
                ours(&model, n, true, runs),
                ours(&model, n, false, runs),
                wrap(&model, n, runs),
            ];
            print!("{n:>4}");
            for (r, s) in results.iter().zip(series.iter_mut()) {
                match r {
                    Some(p) => {
                        let vol = p.volume.map_or("-".to_string(), |v| format!("{v:.2}"));
                        print!(
                            " | {:>4}{} {:>5} {:>5.1} {:<3} {:>7.3}",
                            p.vertices,
                            if p.matched { " " } else { "*" },
                            vol,
                            p.min_angle,
                            if p.verified { "yes" } else { "no" },
                            p.seconds
                        );
                        if let Some(v) = p.volume {
                            s.points.push((p.vertices as f64, v));
                        }
                    }
                    None => print!(" | {:<29}", "none"),
                }
            }
            println!();
        }
        for s in &mut series {
            s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        panels.push((title, series));
    }
    if panels.is_empty() {
        eprintln!("error: no model to plot");
        std::process::exit(2);
    }
    let picture = draw(&panels);
    if let Err(e) = picture.write_png(&out) {
        eprintln!("error: --out {}: {e}", out.display());
        std::process::exit(2);
    }
    println!("\nwrote {}", out.display());
}

/// The panels side by side, each with its own y range (from the largest round value under
/// the smallest ratio to the smallest above the largest) and the x axis from 0 to 420.
fn draw(panels: &[(&str, Vec<Series>)]) -> Canvas {
    const W: i64 = 520;
    const H: i64 = 440;
    let mut canvas = Canvas::new(W as usize * panels.len(), H as usize, plot::WHITE);
    for (i, (title, series)) in panels.iter().enumerate() {
        let ys = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (1.0, 2.0) };
        let (ticks, decimals) = plot::nice_ticks(lo, hi, 6);
        let step = if ticks.len() > 1 {
            ticks[1] - ticks[0]
        } else {
            1.0
        };
        let y_range = (
            (lo / step).floor() * step,
            (hi / step).ceil() * step + 0.35 * (hi - lo).max(step),
        );
        let (y_ticks, more) = plot::nice_ticks(y_range.0, y_range.1, 6);
        let axes = Axes {
            title: title.to_string(),
            x_label: "cage vertices".into(),
            y_label: "volume ratio".into(),
            x_range: (0.0, 420.0),
            y_range,
            x_ticks: (0..=4).map(|k| 100.0 * k as f64).collect(),
            y_ticks,
            y_decimals: decimals.max(more),
        };
        plot::panel(&mut canvas, (i as i64 * W, 0, W, H), &axes, series);
    }
    canvas
}
