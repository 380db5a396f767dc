//! Parts far apart (ours): a model whose connected parts lie far apart gets one grid, and one
//! pipeline run, per cluster of parts, and a joined cage that follows each part, verified as
//! one. Models are made here of icospheres (`obbcage_support::spheres`), each in a fraction of
//! a second.
//!
//! Tier: fast (about 7 s in a release build on two cores).

mod common;

use common::{error_lines, run, scratch};
use obbcage::io::{encode_mesh, Format};
use obbcage::stages::voxel::parts::Parts;
use obbcage::{
    generate_cage, generate_levels, Cage, CageParams, Error, Mesh, ShrinkParams, Voxelized,
};
use obbcage_support::spheres::{icosphere, joined, spheres};

fn verified(result: Result<Cage, Error>, what: &str) -> Cage {
    match result {
        Ok(cage) => {
            assert!(
                cage.verification.passed(),
                "{what}: {:?}",
                cage.verification.failures()
            );
            cage
        }
        Err(e) => panic!("{what}: {e}"),
    }
}

/// Connected components of a cage's triangles.
fn components(mesh: &Mesh) -> usize {
    let roots = mesh.vertex_components();
    let mut r: Vec<u32> = mesh
        .triangles()
        .iter()
        .map(|t| roots[t[0] as usize])
        .collect();
    r.sort_unstable();
    r.dedup();
    r.len()
}

fn two_spheres() -> Mesh {
    spheres(&[[0.0; 3], [600.0, 0.0, 0.0]], 1.0, 3)
}

#[test]
fn two_unit_spheres_600_apart_get_a_tight_cage_each() {
    let model = two_spheres();
    let cage = verified(generate_cage(&model, &CageParams::default()), "two spheres");
    let ratio = cage.metrics.volume_ratio.unwrap();
    assert!(ratio < 3.0, "volume ratio {ratio}");
    assert_eq!(components(&cage.mesh), 2);
    let parts = cage.info.parts.as_ref().expect("the report has the parts");
    assert_eq!((parts.parts, parts.clusters.len()), (2, 2));
    for c in &parts.clusters {
        assert!(c.merged.is_empty(), "{:?}", c.merged);
        assert!(c.volume_ratio.unwrap() < 3.0, "{c:?}");
    }
    // The cluster cages lie where the joined cage says, each around its sphere.
    let second = &parts.clusters[1];
    assert_eq!(second.first_cage_vertex, parts.clusters[0].cage_vertices);
    assert!(cage.mesh.positions()[second.first_cage_vertex..]
        .iter()
        .all(|p| p[0] > 500.0));
    // One grid over both spends its cells between them: one box around all.
    let mut one = CageParams::default();
    one.voxel.parts = Parts::OneGrid;
    let loose = verified(generate_cage(&model, &one), "one grid");
    assert!(loose.metrics.volume_ratio.unwrap() > 100.0);
    // There the flow could keep the angle rule at 8 vertices only by growing a hundredfold:
    // its cage is not kept over the previous method's thin box, which breaks the rule. Clean
    // triangles may cost at most a tenth more volume.
    one.improve.tightening = one.improve.tightening.clone().without_shrink();
    let thin = verified(generate_cage(&model, &one), "one grid, no flow");
    let angle = thin
        .info
        .improve
        .as_ref()
        .expect("improved")
        .after
        .min_angle_deg;
    assert!(angle < 15.0, "the thin box's smallest angle {angle}");
    let (flow, before) = (loose.mesh.signed_volume(), thin.mesh.signed_volume());
    assert!(
        flow <= (1.0 + ShrinkParams::default().clean_volume_cost) * before,
        "{flow} against {before}"
    );
    // The same input gives the same bytes.
    let again = generate_cage(&model, &CageParams::default()).unwrap();
    assert_eq!(
        encode_mesh(&cage.mesh, Format::Obj),
        encode_mesh(&again.mesh, Format::Obj)
    );
}

/// 100 small spheres: on a 10 x 10 grid 10 units apart, or (`irregular`) in clumps of
/// touching spheres and a few loners.
fn hundred(irregular: bool) -> Vec<[f64; 3]> {
    (0..100)
        .map(|i| {
            let (x, y) = ((i % 10) as f64 * 10.0, (i / 10) as f64 * 10.0);
            if irregular {
                // Spheres 3k, 3k+1 and 3k+2 in a row, 1.9 apart (overlapping), k-th clump on a
                // slanted grid; the last sphere alone.
                let k = (i / 3) as f64;
                [
                    (k % 6.0) * 9.0 + (i % 3) as f64 * 1.9,
                    (k / 6.0).floor() * 11.0 + k * 0.7,
                    k * 0.3,
                ]
            } else {
                [x, y, 0.0]
            }
        })
        .collect()
}

#[test]
fn a_hundred_small_parts_are_each_followed() {
    let model = spheres(&hundred(false), 1.0, 2);
    let cage = verified(generate_cage(&model, &CageParams::default()), "grid of 100");
    let parts = cage.info.parts.as_ref().unwrap();
    assert_eq!((parts.parts, parts.clusters.len()), (100, 100));
    assert!(components(&cage.mesh) >= 100);
    let ratio = cage.metrics.volume_ratio.unwrap();
    assert!(ratio < 3.0, "volume ratio {ratio}");
    // The cell budget coarsens every cluster alike, and never below one grid's voxels.
    let sizes: Vec<f64> = parts.clusters.iter().map(|c| c.voxel_size).collect();
    assert!(sizes.iter().all(|&s| s == sizes[0]), "{sizes:?}");
    assert!(sizes[0] > 2.0 / 48.0 && sizes[0] < cage.info.initial_box_diagonal / 48.0);

    let model = spheres(&hundred(true), 1.0, 2);
    let cage = verified(generate_cage(&model, &CageParams::default()), "clumps");
    let parts = cage.info.parts.as_ref().unwrap();
    // 33 clumps of three overlapping spheres and one loner.
    assert_eq!((parts.parts, parts.clusters.len()), (100, 34));
    assert!(components(&cage.mesh) >= 34);
    assert!(cage.metrics.volume_ratio.unwrap() < 3.0);
}

#[test]
fn clusters_whose_cages_would_meet_are_run_as_one() {
    // Gap 0: unit spheres 0.0005 apart are clusters of their own, but a cage of a few
    // vertices around each reaches farther than that: their bounding boxes meet, so they are
    // merged, run again as one, and the cage verifies. (0.1 apart, each keeps its own cage.)
    let model = spheres(&[[0.0; 3], [2.0005, 0.0, 0.0], [40.0, 0.0, 0.0]], 1.0, 2);
    let mut params = CageParams::default();
    params.voxel.parts = Parts::Clusters {
        gap: 0.0,
        budget: 8.0,
    };
    let cage = verified(generate_cage(&model, &params), "near spheres");
    let parts = cage.info.parts.as_ref().unwrap();
    assert_eq!(parts.clusters.len(), 2);
    assert_eq!(parts.clusters[0].parts, 2);
    assert!(
        parts.clusters[0].merged[0].contains("met"),
        "{:?}",
        parts.clusters[0].merged
    );
    assert!(parts.clusters[1].merged.is_empty());
}

#[test]
fn a_part_that_cannot_be_voxelized_alone_goes_with_the_nearest() {
    // A flat square far from two spheres has no volume of its own: it joins the nearer sphere.
    let square = Mesh::new(
        vec![
            [300.0, 0.0, 0.0],
            [301.0, 0.0, 0.0],
            [301.0, 1.0, 0.0],
            [300.0, 1.0, 0.0],
        ],
        vec![[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]],
    )
    .unwrap();
    let model = joined(&[
        icosphere([0.0; 3], 1.0, 2),
        icosphere([400.0, 0.0, 0.0], 1.0, 2),
        square,
    ]);
    let cage = verified(generate_cage(&model, &CageParams::default()), "square");
    let parts = cage.info.parts.as_ref().unwrap();
    assert_eq!((parts.parts, parts.clusters.len()), (3, 2));
    assert_eq!(parts.clusters[1].parts, 2);
    assert!(
        parts.clusters[1].merged[0].contains("could not be voxelized"),
        "{:?}",
        parts.clusters[1].merged
    );
}

#[test]
fn budgets_levels_and_refinement_work_across_clusters() {
    let model = spheres(&[[0.0; 3], [50.0, 0.0, 0.0], [0.0, 80.0, 0.0]], 1.0, 3);
    // A budget is shared in proportion to each cluster's boxes (one each here).
    let mut budget = CageParams::default();
    budget.improve.max_vertices = Some(30);
    budget.improve.min_vertices = Some(30);
    let cage = verified(generate_cage(&model, &budget), "budget");
    let shares: Vec<Option<u32>> = cage
        .info
        .parts
        .as_ref()
        .unwrap()
        .clusters
        .iter()
        .map(|c| c.max_vertices)
        .collect();
    assert_eq!(shares, [Some(10), Some(10), Some(10)]);
    assert!(
        cage.metrics.cage_vertices > 24,
        "{}",
        cage.metrics.cage_vertices
    );

    // Each level is the cage generate_cage gives at that level.
    let levels = [(0.75, 0.3), (0.9, 0.8)];
    let run = generate_levels(&model, &CageParams::default(), &levels).unwrap();
    assert_eq!(run.voxelized.grids().len(), 3);
    for (level, result) in levels.iter().zip(&run.cages) {
        let cage = verified(result.as_ref().cloned().map_err(|e| panic!("{e}")), "level");
        let single = generate_cage(&model, &CageParams::default().with_level(*level)).unwrap();
        assert_eq!(
            encode_mesh(&cage.mesh, Format::Obj),
            encode_mesh(&single.mesh, Format::Obj)
        );
    }

    // Leaf ids are those of the joined tree: refining the second cluster's only leaf (id 1)
    // leaves the first and third clusters' cages as they were.
    let base = verified(generate_cage(&model, &CageParams::default()), "base");
    assert_eq!(base.tree.leaves, [0, 1, 2]);
    let mut refine = CageParams::default();
    refine.refine.leaves = vec![1];
    let refined = verified(generate_cage(&model, &refine), "refined");
    let r = refined
        .info
        .refinement
        .as_ref()
        .expect("a refinement report");
    assert_eq!(r.refined.len() + r.refused.len(), 1);
    if let Some(leaf) = r.refined.first() {
        assert_eq!(leaf.id, 1);
        // New nodes come after every cluster's own.
        assert!(leaf.leaves.iter().all(|&l| l >= 3), "{:?}", leaf.leaves);
        assert_eq!(refined.tree.nodes[1].children.len(), 2);
    }
    let (b, n) = (
        &base.info.parts.as_ref().unwrap().clusters,
        &refined.info.parts.as_ref().unwrap().clusters,
    );
    assert_eq!(
        base.mesh.positions()[..b[0].cage_vertices],
        refined.mesh.positions()[..n[0].cage_vertices]
    );
    assert_eq!(
        base.mesh.positions()[b[2].first_cage_vertex..],
        refined.mesh.positions()[n[2].first_cage_vertex..]
    );
    // An id that is no leaf of the joined tree is the input's fault, naming the leaves.
    refine.refine.leaves = vec![7];
    match generate_cage(&model, &refine) {
        Err(e) => assert!(
            e.is_input_error() && e.to_string().contains("0, 1, 2"),
            "{e}"
        ),
        Ok(_) => panic!("leaf 7 was refined"),
    }
    // A cage's tree from several grids cannot be refined on its own.
    let voxelized = Voxelized::new(&model, &CageParams::default().voxel).unwrap();
    match voxelized.refine(&base.tree, &CageParams::default()) {
        Err(e) => assert!(e.is_input_error(), "{e}"),
        Ok(_) => panic!("a joined tree was refined"),
    }
}

#[test]
fn the_command_line_says_what_it_did_and_refuses_what_it_cannot() {
    let dir = scratch("parts-cli");
    obbcage::io::write_mesh(&dir.join("two.obj"), &two_spheres()).unwrap();
    let out = run(
        &dir,
        &[
            "generate",
            "two.obj",
            "-o",
            "two.cage.obj",
            "--report",
            "two.json",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("2 parts in 2 clusters"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("two.json")).unwrap()).unwrap();
    assert_eq!(
        report["info"]["parts"]["clusters"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    for (args, problem) in [
        (
            &["--parts", "one-grid", "--parts-gap", "2"][..],
            "--parts-gap",
        ),
        (&["--parts-gap=-1"][..], "gap"),
        (&["--parts-budget", "0"][..], "budget"),
        (
            &["--method", "voxel", "--parts", "clusters"][..],
            "--method voxel",
        ),
    ] {
        let mut all = vec!["generate", "two.obj", "-o", "bad.obj"];
        all.extend_from_slice(args);
        let out = run(&dir, &all);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let lines = error_lines(&out);
        assert!(
            lines.len() == 1 && lines[0].contains(problem),
            "{args:?}: {lines:?}"
        );
        assert!(!dir.join("bad.obj").exists());
    }
}
