//! The fuzz harness, run long: `cargo run --release --example fuzz -- --cases N --seed S`
//! (default 1000 cases of each kind, seed 36) runs N mutated inputs of every kind through the
//! release binary (`obbcage_support::fuzz`) and prints, per kind, how the cases ended and every
//! finding; a finding's input is kept as `fuzz-findings/KIND-CASE` for its regression test.
//! Exit 1 when there is a finding. `--in-process` runs the cases in this process instead
//! (`obbcage_support::fuzz::in_process`); with `--verbose` it names each case before it runs,
//! so that one that kills the process is the last named.

use obbcage_support::fuzz::{Kind, Runner, Tally};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn main() -> std::process::ExitCode {
    let mut cases = 1000usize;
    let mut seed = 36u64;
    let (mut in_process, mut verbose) = (false, false);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--cases" => cases = args.next().and_then(|v| v.parse().ok()).expect("--cases N"),
            "--seed" => seed = args.next().and_then(|v| v.parse().ok()).expect("--seed S"),
            "--in-process" => in_process = true,
            "--verbose" => verbose = true,
            "--write" => {
                // `--write KIND:CASE`: writes that case's input to fuzz-findings/KIND-CASE.
                let spec = args.next().expect("--write KIND:CASE");
                let (name, case) = spec.split_once(':').expect("KIND:CASE");
                let kind = Kind::ALL
                    .into_iter()
                    .find(|k| k.name() == name)
                    .expect("a kind");
                let (input, mutations) =
                    obbcage_support::fuzz::case_input(kind, seed, case.parse().expect("CASE"));
                let _ = std::fs::create_dir_all("fuzz-findings");
                let path = format!("fuzz-findings/{name}-{case}");
                std::fs::write(&path, input).expect("written");
                println!("{path}: {}", mutations.join(", "));
                return std::process::ExitCode::SUCCESS;
            }
            _ => panic!(
                "usage: fuzz [--cases N] [--seed S] [--in-process [--verbose]] [--write KIND:CASE]"
            ),
        }
    }
    if in_process {
        let mut found = 0;
        for kind in Kind::ALL {
            let mut taken = 0;
            for case in 0..cases {
                if verbose {
                    eprintln!("{} case {case}", kind.name());
                }
                match obbcage_support::fuzz::in_process(kind, seed, case) {
                    Ok(ok) => taken += usize::from(ok),
                    Err(p) => {
                        found += 1;
                        eprintln!("finding: {} case {case}: {p}", kind.name());
                    }
                }
            }
            println!(
                "{}: {cases} cases, {taken} taken, the rest refused",
                kind.name()
            );
        }
        return if found == 0 {
            std::process::ExitCode::SUCCESS
        } else {
            std::process::ExitCode::FAILURE
        };
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let bin = root.join("target/release/obbcage");
    assert!(
        bin.exists(),
        "build the binary first: cargo build --release"
    );
    let dir = std::env::temp_dir().join(format!("obbcage-fuzz-{}", std::process::id()));
    let runner = Runner::new(&bin, &dir, Duration::from_secs(120));
    let mut found = 0;
    println!("| kind | cases | exit 0 | exit 1 | exit 2 | findings | seconds |");
    println!("|---|---|---|---|---|---|---|");
    for kind in Kind::ALL {
        let start = Instant::now();
        let mut tally = Tally::default();
        let mut findings = Vec::new();
        for case in 0..cases {
            findings.extend(runner.run(kind, seed, case, &mut tally));
        }
        println!(
            "| {} | {cases} | {} | {} | {} | {} | {:.1} |",
            kind.name(),
            tally.exits[0],
            tally.exits[1],
            tally.exits[2],
            findings.len(),
            start.elapsed().as_secs_f64()
        );
        for f in &findings {
            let keep = PathBuf::from("fuzz-findings").join(format!("{}-{}", kind.name(), f.case));
            let _ = std::fs::create_dir_all("fuzz-findings");
            let _ = std::fs::write(&keep, &f.input);
            eprintln!(
                "finding: {} case {} ({}): {}; {} (input kept as {})",
                kind.name(),
                f.case,
                f.mutations.join(", "),
                f.problem,
                f.stderr,
                keep.display()
            );
        }
        found += findings.len();
    }
    let _ = std::fs::remove_dir_all(&dir);
    if found == 0 {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    }
}
