//! Invariants over a catalogue of real meshes, tagged by property: every cage must pass the
//! exact verification (closed, oriented 2-manifold, no self-intersection, no contact with the
//! model, model strictly inside), stay within a vertex budget and have no handle the model has
//! not (its genus at most the model's, on every level of a hierarchy too).
//!
//! Tier: catalogue, the slow one (about 80 s in a release build on two cores, as long as the
//! fast tier's crates together). The models and what is known of each are listed once, in
//! `models/catalogue.txt`. `cargo test --release` runs both tiers, `cargo test-fast` all but
//! this crate.

use obbcage::io::read_mesh;
use obbcage::stages::verify::verify;
use obbcage::{generate_cage, generate_levels, CageParams, ShrinkParams, Tightening};
use obbcage_support::catalogue::{self, Model};
use obbcage_support::models;
use std::path::PathBuf;

/// How much more volume the shrink flow's keep rules allow a cage that keeps the angle rule,
/// as a factor ([`ShrinkParams::clean_volume_cost`]).
fn clean_cost() -> f64 {
    1.0 + ShrinkParams::default().clean_volume_cost
}

/// A coarse cage: more than this many vertices is a regression.
const VERTEX_BUDGET: usize = 2000;

/// The levels every model must pass too (the paper's horse levels, Fig. 12).
const LEVELS: [(f64, f64); 2] = [(0.75, 0.3), (0.8, 0.6)];

/// The pipeline variants every model must pass: everything on, and each optional stage off.
fn variants() -> Vec<(&'static str, CageParams)> {
    let mut no_merge = CageParams::default();
    no_merge.merge.enabled = false;
    let mut no_improve = CageParams::default();
    no_improve.improve.enabled = false;
    let mut no_tighten = CageParams::default();
    no_tighten.improve.tightening = Tightening::Off;
    let mut no_shrink = CageParams::default();
    no_shrink.improve.tightening = no_shrink.improve.tightening.clone().without_shrink();
    vec![
        ("default", CageParams::default()),
        ("no-merge", no_merge),
        ("no-improve", no_improve),
        ("no-tighten", no_tighten),
        ("no-shrink", no_shrink),
    ]
}

fn check(file: &str) {
    let entry = catalogue::find(file)
        .filter(|e| e.catalogue)
        .expect("in the catalogue");
    let model = read_mesh(&models().join(entry.file)).unwrap_or_else(|e| panic!("{e}"));
    let mut volumes = Vec::new();
    for (variant, params) in variants() {
        let cage = check_with(&model, &entry, &format!("{file} ({variant})"), &params);
        volumes.push((variant, cage.mesh.signed_volume(), smallest_angle(&cage)));
        if variant == "default" {
            // Measured: 15.0 to 21.1 on the catalogue.
            assert_clean_angles(&cage, file);
            assert_no_more_bridged(&cage, &entry);
        }
    }
    // Every level of a hierarchy keeps the genus bound too.
    let run = generate_levels(&model, &CageParams::default(), &LEVELS).unwrap();
    for (level, cage) in LEVELS.iter().zip(&run.cages) {
        let cage = cage
            .as_ref()
            .unwrap_or_else(|e| panic!("{file} level {level:?}: {e}"));
        assert_genus_bound(cage, &format!("{file} level {level:?}"));
    }
    // Tightening only ever moves vertices inward: the default cage is smaller.
    let variant = |name: &str| volumes.iter().find(|v| v.0 == name).expect("variant");
    let volume = |name: &str| variant(name).1;
    assert!(
        volume("default") < volume("no-tighten"),
        "{file}: tightening did not shrink the cage: {volumes:?}"
    );
    // The shrink flow keeps its cage only when it is smaller than the previous method's, or
    // clean (every angle at the rule, asserted above) where that one is not, and at most a
    // tenth larger (at the defaults both have the count: there is no budget to miss).
    let clean = |name: &str| variant(name).2.is_some_and(keeps_rule);
    assert!(
        volume("default") <= volume("no-shrink")
            || (!clean("no-shrink") && volume("default") <= clean_cost() * volume("no-shrink")),
        "{file}: the shrink flow grew the cage: {volumes:?}"
    );
}

fn check_with(
    model: &obbcage::mesh::Mesh,
    entry: &Model,
    file: &str,
    params: &CageParams,
) -> obbcage::Cage {
    let cage = generate_cage(model, params).unwrap_or_else(|e| panic!("{file}: {e}"));
    let v = &cage.verification;
    assert!(v.passed(), "{file}: {:?}", v.failures());
    assert!(v.closed && v.oriented && v.manifold, "{file}: topology");
    assert_eq!(v.self_intersecting_pairs, 0, "{file}: self-intersections");
    assert_eq!(v.cage_model_pairs, 0, "{file}: cage meets model");
    assert_eq!(v.inside_fraction, 1.0, "{file}: model not inside");
    // Merged solids go into the union with their far faces exactly in their boxes' planes, so
    // the first attempt passes: no repair has to undo the merges.
    assert_eq!(cage.info.repairs, 0, "{file}: repaired");
    assert_eq!(
        cage.info.merged_solids, cage.info.merge.kept,
        "{file}: merges undone"
    );
    let m = &cage.metrics;
    assert!(
        m.cage_vertices >= 8 && m.cage_vertices <= VERTEX_BUDGET,
        "{file}: {} cage vertices",
        m.cage_vertices
    );
    assert_eq!(m.cage_vertices, cage.mesh.positions().len());
    // Parts far apart get a grid each; the catalogue's parts (the octopus's eyes) lie on the
    // body, so each model stays on one grid, as before clustering.
    match &cage.info.parts {
        None => assert_eq!(entry.parts, 1, "{file}: parts not reported"),
        Some(p) => {
            assert_eq!(p.parts, entry.parts, "{file}: parts");
            assert_eq!(p.clusters.len(), 1, "{file}: split into clusters");
        }
    }
    assert!(
        m.obbs >= entry.parts,
        "{file}: {} boxes for {} parts",
        m.obbs,
        entry.parts
    );
    assert!(
        m.scaled_distance_min > 0.0,
        "{file}: a cage vertex touches the model"
    );
    assert!(
        m.scaled_distance_max < 0.5,
        "{file}: max scaled distance {}",
        m.scaled_distance_max
    );
    if entry.watertight {
        let ratio = m
            .volume_ratio
            .unwrap_or_else(|| panic!("{file}: closed model without volume ratio"));
        assert!(ratio > 1.0 && ratio < 12.0, "{file}: volume ratio {ratio}");
    }
    assert_eq!(
        m.model_genus,
        Some(entry.genus),
        "{file}: the model's genus"
    );
    assert_genus_bound(&cage, file);
    // A closed orientable surface has an even Euler characteristic (a consistency check on the
    // shell extraction and the welding of its vertices).
    let edges = 3 * cage.mesh.triangles().len() / 2;
    let euler =
        cage.mesh.positions().len() as i64 - edges as i64 + cage.mesh.triangles().len() as i64;
    assert_eq!(euler % 2, 0, "{file}: odd Euler characteristic {euler}");
    // Verification is independent of the pipeline: re-running it on the returned mesh agrees.
    assert!(
        verify(&cage.mesh, model).unwrap().passed(),
        "{file}: re-verification"
    );
    // Provenance: without improvement every vertex lies on some solid and every triangle in
    // some solid's face. The improvement may tilt triangles off the solids and split edges it
    // flipped earlier, so then most, not all, vertices lie on a solid; the tightening moves
    // vertices off them, but each still has a nearest solid.
    let p = &cage.provenance;
    assert_eq!(p.vertex_solids.len(), cage.mesh.positions().len());
    assert_eq!(p.nearest_solid.len(), cage.mesh.positions().len());
    assert!(p
        .nearest_solid
        .iter()
        .all(|&s| (s as usize) < cage.solids.len()));
    let on_solid = p.vertex_solids.iter().filter(|s| !s.is_empty()).count();
    if cage.info.improve.is_none() {
        assert_eq!(
            on_solid,
            p.vertex_solids.len(),
            "{file}: a vertex on no solid"
        );
        assert!(
            p.face_solid.iter().all(|s| s.is_some()),
            "{file}: a face on no solid"
        );
    } else if params.improve.tightening == Tightening::Off {
        assert!(
            10 * on_solid >= 9 * p.vertex_solids.len(),
            "{file}: {on_solid} of {} vertices on a solid",
            p.vertex_solids.len()
        );
    }
    // The improvement (2.5) never makes the triangles worse by the paper's measures.
    if let Some(r) = &cage.info.improve {
        let (b, a) = (&r.before, &r.after);
        assert!(a.caps <= b.caps, "{file}: caps {} -> {}", b.caps, a.caps);
        // The paper asks for none.
        assert_eq!(a.caps, 0, "{file}: {} caps left", a.caps);
        assert!(
            a.needles < b.needles,
            "{file}: needles {} -> {}",
            b.needles,
            a.needles
        );
        assert!(
            a.high_valence <= b.high_valence,
            "{file}: valence>8 {} -> {}",
            b.high_valence,
            a.high_valence
        );
        assert!(
            a.min_angle_deg >= b.min_angle_deg,
            "{file}: min angle {} -> {}",
            b.min_angle_deg,
            a.min_angle_deg
        );
        assert!(
            a.vertices < b.vertices,
            "{file}: vertices {} -> {}",
            b.vertices,
            a.vertices
        );
    }
    cage
}

/// The smallest triangle angle of an improved cage, degrees (its report's).
fn smallest_angle(cage: &obbcage::Cage) -> Option<f64> {
    cage.info.improve.as_ref().map(|i| i.after.min_angle_deg)
}

/// Whether a smallest angle of `degrees` keeps the rule of issue 14: 15 degrees or more (to
/// within the rounding of its measure, as the improvement reads it).
fn keeps_rule(degrees: f64) -> bool {
    degrees >= 15.0 - 1e-9
}

/// Clean triangles (issue 14): every angle of the cage 15 degrees or more.
fn assert_clean_angles(cage: &obbcage::Cage, what: &str) {
    let angle = smallest_angle(cage).expect("improved");
    assert!(keeps_rule(angle), "{what}: smallest angle {angle} under 15");
}

/// The cage has no handle the model has not: its genus, as reported and as its Euler
/// characteristic gives it (2 per component minus V - E + F, halved), is at most the model's.
/// The no-worse rule of issue 34: the default cage bridges no more of the model's gaps than the
/// release before it (`bridged` in models/catalogue.txt, rounded up), and a model has gap
/// points where the catalogue says so.
fn assert_no_more_bridged(cage: &obbcage::Cage, entry: &Model) {
    let now = cage.metrics.bridged_gaps;
    match (entry.bridged, now) {
        (Some(before), Some(now)) => assert!(
            now <= before,
            "{}: bridged gaps {now:.4}, more than the {before} before",
            entry.file
        ),
        (None, None) => {}
        (before, now) => panic!(
            "{}: bridged gaps {now:?}, the catalogue says {before:?}",
            entry.file
        ),
    }
}

fn assert_genus_bound(cage: &obbcage::Cage, what: &str) {
    let mesh = &cage.mesh;
    let mut roots = mesh.vertex_components();
    roots.sort_unstable();
    roots.dedup();
    let (v, f) = (mesh.positions().len() as i64, mesh.triangles().len() as i64);
    let chi = v - 3 * f / 2 + f;
    let genus = (2 * roots.len() as i64 - chi) / 2;
    assert_eq!(genus, cage.metrics.cage_genus as i64, "{what}: cage genus");
    let model = cage.metrics.model_genus.expect("a mesh has a genus");
    assert!(
        cage.metrics.cage_genus <= model,
        "{what}: a genus-{} cage for a genus-{model} model ({} fillers)",
        cage.metrics.cage_genus,
        cage.info.handles.fillers
    );
}

/// One test per model tagged `catalogue` in `models/catalogue.txt`, and the files they check
/// ([`TESTED`], held against the file by `every_catalogue_model_has_its_test`).
macro_rules! catalogue_tests {
    ($($name:ident => $file:literal),* $(,)?) => {
        $(#[test] fn $name() { check($file); })*
        const TESTED: &[&str] = &[$($file),*];
    };
}

catalogue_tests! {
    homer => "homer.off",
    horse => "horse.off",
    fertility_genus_4 => "fertility.off",
    torus_genus_1 => "tsttorusmodel.off",
    octopus_4_parts => "octopus.off",
    cow_non_manifold_vertex => "cow.obj",
    armadillo => "armadillo.obj",
    spot => "spot.obj",
    elephant => "elephant.obj",
    bunny => "bunny.off",
    dancer => "dancer2_decimated.off",
    eight_genus_2 => "eight.off",
}

#[test]
fn every_other_shipped_model_keeps_the_genus_bound_at_every_level() {
    // The models of models/ outside the catalogue (the open shark and teapot, the dino with its
    // non-manifold edges, ...), at the defaults and at both levels, from one voxelization.
    let mut files: Vec<PathBuf> = std::fs::read_dir(models())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_str().unwrap();
            let mesh = [".off", ".obj", ".stl", ".ply"]
                .iter()
                .any(|x| name.ends_with(x));
            mesh && !catalogue::catalogue().iter().any(|e| e.file == name)
        })
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    let defaults = CageParams::default();
    let levels = [
        (defaults.tree.eta, defaults.tree.varsigma),
        LEVELS[0],
        LEVELS[1],
    ];
    for path in files {
        let model = read_mesh(&path).unwrap();
        let run = generate_levels(&model, &defaults, &levels).unwrap();
        let listed = catalogue::find(path.file_name().unwrap().to_str().unwrap());
        for (k, (level, cage)) in levels.iter().zip(&run.cages).enumerate() {
            let what = format!("{} level {level:?}", path.display());
            let cage = cage.as_ref().unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(cage.verification.passed(), "{what}");
            assert_genus_bound(cage, &what);
            if k == 0 {
                // At the defaults here too (measured: 15.0 to 15.1; polygirl was 8.0 before
                // the flow's slides and later rounds).
                assert_clean_angles(cage, &what);
            }
            // A model that models/catalogue.txt lists for the examples only: what it says of
            // the model holds.
            if let Some(entry) = &listed {
                let parts = cage.info.parts.as_ref().map_or(1, |p| p.parts);
                assert_eq!(parts, entry.parts, "{what}: parts");
                assert_eq!(cage.metrics.model_genus, Some(entry.genus), "{what}: genus");
                if entry.watertight {
                    assert!(
                        cage.metrics.volume_ratio.is_some(),
                        "{what}: no volume ratio"
                    );
                }
            }
        }
    }
}

#[test]
fn every_catalogue_model_has_its_test() {
    // Each model tagged `catalogue` in models/catalogue.txt has one test above, and each test
    // one such model.
    let mut listed: Vec<&str> = catalogue::catalogue().iter().map(|e| e.file).collect();
    let mut tested = TESTED.to_vec();
    listed.sort_unstable();
    tested.sort_unstable();
    assert_eq!(tested, listed);
}

/// The smallest fill (voxel volume over box volume) of the boxes that T1 and T2 ended.
fn least_terminated_fill(cage: &obbcage::Cage) -> f64 {
    let cell = cage.info.voxel_size.powi(3);
    cage.tree
        .nodes
        .iter()
        .filter(|n| matches!(n.outcome, obbcage::stages::tree::Outcome::Terminated))
        .map(|n| n.voxels as f64 * cell / n.obb.volume())
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn no_box_ends_mostly_empty() {
    // The horse at the paper's (0.75, 0.3): without the fill rule, one box that T1 and T2 end
    // holds the chest and both front legs and is under a tenth full.
    let model = read_mesh(&models().join("horse.off")).unwrap();
    let mut params = CageParams::default();
    params.tree.eta = 0.75;
    params.tree.varsigma = 0.3;
    let filled = generate_cage(&model, &params).unwrap();
    let least = least_terminated_fill(&filled);
    assert!(
        least >= params.tree.min_stop_fill,
        "a box ended {least} full"
    );
    params.tree.min_stop_fill = 0.0;
    let loose = generate_cage(&model, &params).unwrap();
    assert!(least_terminated_fill(&loose) < 0.15);
    assert!(
        filled.metrics.volume_ratio.unwrap() < loose.metrics.volume_ratio.unwrap(),
        "the fill rule did not tighten the cage"
    );
}

#[test]
fn the_paper_profile_gets_homer_near_table_1() {
    // Homer is the paper's own file: the profile should come within 3 boxes of Table 1's, within
    // a quarter of its cage vertex count and within a tenth of its max scaled distance.
    let row = obbcage_support::paper::TABLE_1
        .iter()
        .find(|r| r.file == "homer.off")
        .expect("Homer's row");
    let model = read_mesh(&models().join(row.file)).unwrap();
    let cage = generate_cage(&model, &CageParams::paper()).unwrap();
    let m = &cage.metrics;
    assert!(
        cage.verification.passed(),
        "{:?}",
        cage.verification.failures()
    );
    assert!(
        m.obbs.abs_diff(row.obbs) <= 3,
        "{} OBBs, Table 1 {}",
        m.obbs,
        row.obbs
    );
    assert!(
        m.cage_vertices.abs_diff(row.cage_vertices) * 4 <= row.cage_vertices,
        "{} cage vertices, Table 1 {}",
        m.cage_vertices,
        row.cage_vertices
    );
    assert!(
        m.scaled_distance_max <= 1.1 * row.max,
        "max scaled distance {}, Table 1 {}",
        m.scaled_distance_max,
        row.max
    );
    // None of our additions ran.
    let improve = cage
        .info
        .improve
        .as_ref()
        .expect("the paper improves the mesh");
    assert_eq!(improve.moves, 0);
}

/// Model `file` of `models/`, the default parameters at a budget of `n` vertices
/// (`--min-vertices n --max-vertices n`) and its cage there, verified.
fn at_budget(file: &str, n: u32) -> (obbcage::mesh::Mesh, CageParams, obbcage::Cage) {
    let model = read_mesh(&models().join(file)).unwrap();
    let mut params = CageParams::default();
    params.improve.min_vertices = Some(n);
    params.improve.max_vertices = Some(n);
    let cage = generate_cage(&model, &params).unwrap();
    assert_verified(&cage);
    (model, params, cage)
}

fn assert_verified(cage: &obbcage::Cage) {
    assert!(
        cage.verification.passed(),
        "{:?}",
        cage.verification.failures()
    );
}

#[test]
fn a_later_round_that_loses_an_angle_is_run_again_and_kept() {
    // The dancer at 250 vertices: two of its later rounds gain volume at the count but leave a
    // triangle under 15 degrees, so they used to be thrown away, and the rounds stopped at the
    // first. Run again with angle-keeping splits, they are kept.
    let (model, mut params, rounds) = at_budget("dancer2_decimated.off", 250);
    if let Some(shrink) = params.improve.tightening.shrink_mut() {
        shrink.rounds = 0;
    }
    let first_only = generate_cage(&model, &params).unwrap();
    assert_verified(&first_only);
    for cage in [&rounds, &first_only] {
        assert_clean_angles(cage, "dancer at 250 vertices");
    }
    let (with, without) = (
        rounds.metrics.volume_ratio.unwrap(),
        first_only.metrics.volume_ratio.unwrap(),
    );
    assert_eq!(
        rounds.metrics.cage_vertices,
        first_only.metrics.cage_vertices
    );
    let report = |cage: &obbcage::Cage| {
        let r = cage.info.improve.as_ref().expect("improved");
        (r.later_rounds_kept, r.later_rounds_rerun)
    };
    let (kept, rerun) = report(&rounds);
    assert!(kept >= 1 && rerun >= 1, "kept {kept}, run again {rerun}");
    assert_eq!(report(&first_only), (0, 0));
    assert!(
        with < 0.99 * without,
        "the later rounds gained nothing: {with} against {without} with the first round only"
    );
}

#[test]
fn the_flow_cage_that_meets_the_budget_wins_over_one_that_misses_it() {
    // The octopus at 40 vertices: the previous method's moves stop at 52 vertices (the guards
    // refuse every further collapse), the flow reaches the 40 with every angle at the rule.
    let (model, mut params, cage) = at_budget("octopus.off", 40);
    assert_eq!(cage.metrics.cage_vertices, 40);
    assert_clean_angles(&cage, "octopus at 40 vertices");
    assert_genus_bound(&cage, "octopus at 40 vertices");
    params.improve.tightening = params.improve.tightening.clone().without_shrink();
    let before = generate_cage(&model, &params).unwrap();
    assert!(
        before.metrics.cage_vertices > 40,
        "the previous method reached {} vertices",
        before.metrics.cage_vertices
    );
}

#[test]
fn a_clean_flow_cage_wins_over_a_slightly_smaller_one_that_breaks_the_angle_rule() {
    // The eight at 16 vertices: both methods reach the count; the previous method's cage has a
    // little less volume (about 1.4%) and an angle under 15 degrees, the flow's has every angle
    // at the rule. Clean triangles come first, for at most a tenth more volume.
    let (model, mut params, cage) = at_budget("eight.off", 16);
    assert_eq!(cage.metrics.cage_vertices, 16);
    assert_clean_angles(&cage, "eight at 16 vertices");
    params.improve.tightening = params.improve.tightening.clone().without_shrink();
    let before = generate_cage(&model, &params).unwrap();
    assert_eq!(before.metrics.cage_vertices, 16);
    let angle = smallest_angle(&before).expect("improved");
    assert!(angle < 15.0, "the previous method reached {angle} degrees");
    let (flow, previous) = (cage.mesh.signed_volume(), before.mesh.signed_volume());
    assert!(
        previous < flow && flow <= clean_cost() * previous,
        "{flow} against {previous}"
    );
}
