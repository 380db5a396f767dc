//! The library on several threads at once: each call makes its own exact numbers (see
//! cpp/cgal.h), so cages and alpha wraps made side by side are those made one after another,
//! and so are the levels of a hierarchy made two at a time.
//!
//! Tier: fast (about 5 s in a release build on two cores).

use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::wrap::alpha_wrap;
use obbcage::{generate_cage, generate_levels, CageParams};
use std::path::PathBuf;

fn model(name: &str) -> Mesh {
    read_mesh(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(name),
    )
    .unwrap()
}

fn cage(model: &Mesh) -> Mesh {
    generate_cage(model, &CageParams::default()).unwrap().mesh
}

fn wrap(model: &Mesh) -> Mesh {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in model.positions() {
        for k in 0..3 {
            (lo[k], hi[k]) = (lo[k].min(p[k]), hi[k].max(p[k]));
        }
    }
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    alpha_wrap(model, diagonal / 10.0, diagonal / 100.0).unwrap()
}

#[test]
fn cages_and_wraps_made_side_by_side_are_those_made_in_turn() {
    let homer = model("homer.off");
    let spot = model("spot.obj");
    let alone = (cage(&homer), cage(&spot), wrap(&spot));
    for _ in 0..2 {
        let together = std::thread::scope(|s| {
            let a = s.spawn(|| cage(&homer));
            let b = s.spawn(|| cage(&spot));
            let c = s.spawn(|| wrap(&spot));
            (a.join().unwrap(), b.join().unwrap(), c.join().unwrap())
        });
        assert_eq!(together.0, alone.0, "homer's cage");
        assert_eq!(together.1, alone.1, "spot's cage");
        assert_eq!(together.2, alone.2, "spot's wrap");
    }
}

#[test]
fn levels_made_two_at_a_time_are_those_made_in_turn() {
    // Three levels, so that one thread takes two of them; two threads allowed makes them side by
    // side (see `generate_levels`), one makes them in turn.
    let spot = model("spot.obj");
    let levels = [(0.75, 0.3), (0.8, 0.6), (0.9, 0.7)];
    let run = |threads: u32| {
        let mut params = CageParams::default();
        params.execution.threads = threads;
        generate_levels(&spot, &params, &levels)
            .unwrap()
            .cages
            .into_iter()
            .map(|c| c.unwrap().mesh)
            .collect::<Vec<_>>()
    };
    let in_turn = run(1);
    let side_by_side = run(2);
    assert_eq!(in_turn.len(), levels.len());
    for (k, (a, b)) in in_turn.iter().zip(&side_by_side).enumerate() {
        assert_eq!(a, b, "level {k}");
    }
    // The levels differ, so a mix-up of their order would show.
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        assert_ne!(in_turn[a], in_turn[b], "levels {a} and {b}");
    }
}
