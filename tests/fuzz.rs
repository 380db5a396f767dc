//! The fuzz harness's fast run (`obbcage_support::fuzz`): a few hundred mutated inputs of every
//! kind through the readers and the library calls in this process, and a few dozen of each
//! through the binary, each of which must end with exit 0, 1 or 2, by itself, with no output
//! after a failure and its inputs untouched. `cargo run --release --example fuzz` runs as many
//! through the binary as asked for.

mod common;

use obbcage_support::fuzz::{in_process, Kind, Runner, Tally};
use std::path::Path;
use std::time::Duration;

/// Cases of each kind in this process, and through the binary (about 25 ms each); the seed
/// is fixed, so a finding is the same on every run.
const IN_PROCESS: usize = 400;
const THROUGH_THE_BINARY: usize = 12;
const SEED: u64 = 36;

#[test]
fn every_kind_of_mutated_input_is_read_or_refused_in_one_line_without_a_panic() {
    let mut problems = Vec::new();
    for kind in Kind::ALL {
        let mut taken = 0;
        for case in 0..IN_PROCESS {
            match in_process(kind, SEED, case) {
                Ok(ok) => taken += usize::from(ok),
                Err(p) => problems.push(format!("{} case {case}: {p}", kind.name())),
            }
        }
        // The mutations reach past the readers: some cases are still taken, and some refused.
        assert!(
            taken > 0 && taken < IN_PROCESS,
            "{}: {taken} of {IN_PROCESS} taken",
            kind.name()
        );
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn every_kind_of_mutated_input_ends_with_0_1_or_2_and_no_output_after_a_failure() {
    let dir = common::scratch("fuzz");
    let runner = Runner::new(Path::new(common::BIN), &dir, Duration::from_secs(60));
    let mut findings = Vec::new();
    for kind in Kind::ALL {
        let mut tally = Tally::default();
        for case in 0..THROUGH_THE_BINARY {
            findings.extend(runner.run(kind, SEED, case, &mut tally));
        }
    }
    let lines: Vec<String> = findings
        .iter()
        .map(|f| {
            format!(
                "{} case {} ({}): {}; {}",
                f.kind.name(),
                f.case,
                f.mutations.join(", "),
                f.problem,
                f.stderr
            )
        })
        .collect();
    assert!(findings.is_empty(), "{}", lines.join("\n"));
}

/// Flat models get a slab cage (issue 36): the flat square and most of its mutations end with
/// exit 0, a verified cage.
#[test]
fn a_flat_model_and_its_mutations_get_cages() {
    let dir = common::scratch("fuzz-flat");
    let runner = Runner::new(Path::new(common::BIN), &dir, Duration::from_secs(60));
    let mut tally = Tally::default();
    let findings: Vec<String> = (0..THROUGH_THE_BINARY)
        .filter_map(|case| runner.run(Kind::Flat, SEED + 1, case, &mut tally))
        .map(|f| format!("case {}: {}; {}", f.case, f.problem, f.stderr))
        .collect();
    assert!(findings.is_empty(), "{}", findings.join("\n"));
    assert!(
        tally.exits[0] > 0,
        "no flat case got a cage: {:?}",
        tally.exits
    );
}

/// The case the issue found by mutation (issue 36): a cage vertex of 0.1834111351e308 made
/// `check` die of SIGFPE. It is refused at reading, with the line.
#[test]
fn a_cage_vertex_near_the_largest_double_is_refused_not_a_signal() {
    let dir = common::scratch("sigfpe");
    let model = obbcage_support::fuzz::model();
    std::fs::write(
        dir.join("model.obj"),
        obbcage::io::encode_mesh(&model, obbcage::io::Format::Obj),
    )
    .unwrap();
    std::fs::write(
        dir.join("cage.obj"),
        "v -0.5 -0.5 -0.5\nv 1.5 -0.5 -0.5\nv -0.5 1.5 -0.5\nv 1.5 1.5 -0.5\n\
         v -0.5 -0.5 1.5\nv 1.5 -0.5 1.5\nv -0.5 1.5 1.5\nv 0.1834111351e308 1.5 1.5\n\
         f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n",
    )
    .unwrap();
    let out = common::run(&dir, &["check", "model.obj", "cage.obj"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let last = stderr.lines().last().unwrap();
    assert!(
        last.contains("cage.obj: line 8: vertex 7 has coordinate 1.834111351e307"),
        "{last}"
    );
}

/// The long run's finding (issue 36; seed 36, obj case 527 and three more like it in PLY and
/// STL): a vertex at 1e-320 beside the cube's corner at 0 made an edge whose squared length is
/// 0, and the shrink flow's NaN from it raised SIGFPE in the exact kernel. It is refused at
/// reading, with the line.
#[test]
fn a_vertex_at_1e_320_beside_one_at_0_is_refused_not_a_signal() {
    let dir = common::scratch("subnormal");
    std::fs::write(
        dir.join("model.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 1 1 1\nf 1 3 4\nv 1 0 1\nf 1 4 2\n\
         v 0  1e-320 0 1\nv 0 1 1\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n\
         f 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n",
    )
    .unwrap();
    let out = common::run(&dir, &["generate", "model.obj", "-o", "c.obj"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("model.obj: line 9: vertex 6 has coordinate 1e-320, other than 0"),
        "{stderr}"
    );
    assert!(!dir.join("c.obj").exists());
}
