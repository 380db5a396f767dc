//! Our cages beside CGAL's alpha wrap at the same vertex count (release build, this machine).
//!
//! ```text
//! cargo run --release --example compare [-- --runs 3 --models DIR --only NAME --pictures DIR]
//! ```
//!
//! With `--pictures DIR`, each model also gets `NAME.ours.png` and `NAME.wrap.png` there (the
//! preview of `--preview`, 900 x 340, without the solids: each cage over the model).
//!
//! For each model: our cage with the default parameters, then the alpha wrap whose vertex count
//! is within 10% of the cage's (alpha searched by `wrap::wrap_to_vertex_count`, offset =
//! alpha / 30); a `*` marks a model where no alpha in the searched range got within 10%.
//! Volume ratio = vol(cage) / vol(model) (closed models only). Distances are scaled by the
//! diagonal of our initial box (as in the catalogue): H = two-sided Hausdorff distance, c->m =
//! largest distance from the cage surface to the model, both sampled (`distance::hausdorff`,
//! at most 0.002 below the true value). Times are medians over the runs; the wrap's time is one
//! wrap at the matched alpha, without the search. Both results go through `verify::verify`.
//! `genus` is the surface's genus (`-` when it has several parts): a large alpha closes holes.
//! `bridged` is the fraction of the model's gap points inside each cage (`metrics.bridged_gaps`,
//! docs/results.md "Bridged gaps").
//! `before` is our previous release's method on the same model (the defaults with
//! `improve.tightening` without the shrink flow, which `--no-shrink` gives byte for byte), at its own vertex count
//! (the same as ours where the flow kept the count it started from). `angle` is the smallest
//! triangle angle in degrees.

use obbcage::distance::hausdorff;
use obbcage::mesh::Mesh;
use obbcage::preview::{self, PreviewParams};
use obbcage::stages::metrics::gaps::{gap_points, GapParams};
use obbcage::stages::metrics::volume_ratio;
use obbcage::stages::verify::{verify, Verification};
use obbcage::wrap::{alpha_wrap, wrap_to_vertex_count, MatchParams};
use obbcage::{generate_cage, CageParams, Error};
use std::path::PathBuf;
use std::time::Instant;

use obbcage_support::catalogue;
use obbcage_support::examples::{median, Options};

/// Sample spacing of the Hausdorff distance, as a fraction of the diagonal: error <= 0.0019.
const SPACING: f64 = 1.0 / 300.0;

/// "yes", or the failed checks in a few characters each.
fn verdict(v: &Verification) -> String {
    if v.passed() {
        return "yes".into();
    }
    let mut f = Vec::new();
    if !(v.closed && v.oriented && v.manifold) {
        f.push("topology".to_string());
    }
    if v.self_intersecting_pairs > 0 {
        f.push(format!("self {}", v.self_intersecting_pairs));
    }
    if v.cage_model_pairs > 0 {
        f.push(format!("touch {}", v.cage_model_pairs));
    }
    if v.inside_fraction < 1.0 {
        f.push(format!("in {:.1}%", 100.0 * v.inside_fraction));
    }
    format!("NO: {}", f.join(", "))
}

/// Genus of a closed surface from its Euler characteristic, or `None` when it has several
/// connected parts (then V - E + F mixes them).
fn genus(mesh: &Mesh) -> Option<i64> {
    let roots = mesh.vertex_components();
    let parts = roots
        .iter()
        .enumerate()
        .filter(|&(v, &r)| r as usize == v)
        .count();
    let (v, f) = (roots.len() as i64, mesh.triangles().len() as i64);
    let euler = v - 3 * f / 2 + f;
    (parts == 1).then_some((2 - euler) / 2)
}

/// The smallest angle of any triangle of `mesh`, in degrees.
fn min_angle(mesh: &Mesh) -> f64 {
    let p = |i: u32| glam::DVec3::from_array(mesh.positions()[i as usize]);
    let angle = |a: glam::DVec3, b: glam::DVec3, c: glam::DVec3| (b - a).angle_between(c - a);
    mesh.triangles()
        .iter()
        .map(|t| {
            let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
            angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
        })
        .fold(f64::INFINITY, f64::min)
        .to_degrees()
}

fn main() {
    let mut pictures: Option<PathBuf> = None;
    let options = Options::parse(
        3,
        "--runs N, --models DIR, --only NAME, --pictures DIR",
        |flag, value| {
            let known = flag == "--pictures";
            if known {
                pictures = Some(PathBuf::from(value));
            }
            known
        },
    );
    let runs = options.runs;
    let params = CageParams::default();
    let mut before_params = CageParams::default();
    before_params.improve.tightening = before_params.improve.tightening.clone().without_shrink();
    let search = MatchParams::default();
    println!(
        "ours = obbcage defaults, wrap = CGAL alpha wrap at the matched vertex count (offset = alpha/30); \
         median of {runs} runs; distances scaled by the initial box diagonal"
    );
    println!(
        "{:<22} {:>11} {:>5} {:>7} {:>7} {:>13} {:>13} {:>13} {:>13}  {:<5} {:<13} {:>4} {:>5} {:>5} {:>5} {:>6} {:>15}",
        "model",
        "#V ours/wr",
        "tries",
        "alpha/d",
        "genus",
        "vol ours/wr",
        "H ours/wr",
        "c->m ours/wr",
        "t(s) ours/wr",
        "ours",
        "wrap verified",
        "angle ours/wr",
        "before: V",
        "vol",
        "angle",
        "genus t(s)",
        "bridged ours/wr"
    );
    let (mut tighter, mut with_volume, mut closer, mut compared) = (0, 0, 0, 0);
    for name in catalogue::examples()
        .into_iter()
        .filter(|n| options.selected(n))
    {
        let Some(model) = options.load(name) else {
            continue;
        };
        let mut ours_times = Vec::new();
        let mut cage = None;
        for _ in 0..runs.max(1) {
            let t = Instant::now();
            let result = generate_cage(&model, &params);
            ours_times.push(t.elapsed().as_secs_f64());
            match result {
                Ok(c) => cage = Some(c),
                Err(Error::Unverified { cage: c, .. }) => cage = Some(*c),
                Err(e) => {
                    println!("{name:<22} no cage: {e}");
                    break;
                }
            }
        }
        let Some(cage) = cage else { continue };
        let t = Instant::now();
        let before = generate_cage(&model, &before_params);
        let before_time = t.elapsed().as_secs_f64();
        let target = cage.mesh.positions().len();
        let matched = match wrap_to_vertex_count(&model, target, &search) {
            Ok(m) => m,
            Err(e) => {
                println!("{name:<22} no alpha wrap: {e}");
                continue;
            }
        };
        let mut wrap_times = Vec::new();
        for _ in 0..runs.max(1) {
            let t = Instant::now();
            let w = alpha_wrap(&model, matched.alpha, matched.offset).expect("wrapped before");
            wrap_times.push(t.elapsed().as_secs_f64());
            assert_eq!(w, matched.mesh, "the alpha wrap is deterministic");
        }
        let wrap = &matched.mesh;
        let wrap_check = verify(wrap, &model).expect("checks run");
        let diagonal = cage.info.initial_box_diagonal;
        let spacing = SPACING * diagonal;
        let h_ours = hausdorff(&cage.mesh, &model, spacing).expect("sampled");
        let h_wrap = hausdorff(wrap, &model, spacing).expect("sampled");
        let (v_ours, v_wrap) = (volume_ratio(&cage.mesh, &model), volume_ratio(wrap, &model));
        if let (Some(a), Some(b)) = (v_ours, v_wrap) {
            with_volume += 1;
            tighter += usize::from(a < b);
        }
        compared += 1;
        closer += usize::from(h_ours.distance() < h_wrap.distance());
        if let Some(dir) = &pictures {
            // Each cage over the model alone, at the same size and views.
            let look = PreviewParams {
                width: 900,
                height: 340,
                ..Default::default()
            };
            let stem = name.split('.').next().unwrap_or(name);
            let ours = preview::render(&model, &[], &cage.mesh, &look).expect("drawn");
            ours.write_png(&dir.join(format!("{stem}.ours.png")))
                .expect("picture written");
            let theirs = preview::render(&model, &[], wrap, &look).expect("drawn");
            theirs
                .write_png(&dir.join(format!("{stem}.wrap.png")))
                .expect("picture written");
        }
        let gaps = gap_points(&model, &GapParams::default(), 2);
        let fmt_bridged = |b: Option<f64>| b.map_or("-".to_string(), |b| format!("{b:.2}"));
        let bridged = format!(
            "{}/{}",
            fmt_bridged(cage.metrics.bridged_gaps),
            fmt_bridged(gaps.bridged(wrap))
        );
        let fmt_genus = |g: Option<i64>| g.map_or("-".to_string(), |g| g.to_string());
        let fmt_vol = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        let before_columns = match &before {
            Ok(b) => format!(
                "{:>5.1}/{:<5.1} {:>4} {:>5} {:>5.1} {:>3} {:>6.3}",
                min_angle(&cage.mesh),
                min_angle(wrap),
                b.mesh.positions().len(),
                fmt_vol(volume_ratio(&b.mesh, &model)),
                min_angle(&b.mesh),
                fmt_genus(genus(&b.mesh)),
                before_time
            ),
            Err(e) => format!("before: no cage ({e})"),
        };
        println!(
            "{:<22} {:>5}/{:<5} {:>4}{} {:>7.4} {:>3}/{:<3} {:>6}/{:<6} {:>6.3}/{:<6.3} {:>6.3}/{:<6.3} {:>6.3}/{:<6.3}  {:<5} {:<13} {} {:>15}",
            name,
            target,
            wrap.positions().len(),
            matched.tries,
            if matched.within_tolerance { " " } else { "*" },
            matched.alpha / diagonal,
            fmt_genus(genus(&cage.mesh)),
            fmt_genus(genus(wrap)),
            fmt_vol(v_ours),
            fmt_vol(v_wrap),
            h_ours.distance() / diagonal,
            h_wrap.distance() / diagonal,
            h_ours.a_to_b / diagonal,
            h_wrap.a_to_b / diagonal,
            median(ours_times),
            median(wrap_times),
            verdict(&cage.verification),
            verdict(&wrap_check),
            before_columns,
            bridged,
        );
    }
    println!(
        "our volume ratio is lower (tighter) on {tighter} of {with_volume} closed models; \
         our Hausdorff distance is lower on {closer} of {compared} models"
    );
}
