//! The data the tests and the examples share through obbcage-support (`tests/support/`): the
//! model list `models/catalogue.txt` and the paper's Table 1 read as they say, and the tiers of
//! the tests cover every test crate.
//!
//! Tier: fast (well under a second: no cage is made).

use obbcage_support::catalogue::{self, parse};
use obbcage_support::models;
use obbcage_support::paper::TABLE_1;

#[test]
fn the_catalogue_lists_each_shipped_model_once() {
    let all = catalogue::all();
    let mut files: Vec<&str> = all.iter().map(|m| m.file).collect();
    files.sort_unstable();
    files.dedup();
    assert_eq!(files.len(), all.len(), "a model listed twice");
    for m in &all {
        assert!(
            models().join(m.file).is_file(),
            "{} is not in models/",
            m.file
        );
    }
    assert!(!catalogue::catalogue().is_empty());
}

#[test]
fn the_examples_run_the_test_catalogue() {
    let examples = catalogue::examples();
    for m in catalogue::catalogue() {
        assert!(
            examples.contains(&m.file),
            "{} is not in the examples",
            m.file
        );
    }
}

#[test]
fn a_catalogue_line_reads_as_its_columns_say() {
    let text =
        "# a comment\n\n  cow.obj  1 no 0 0.5 catalogue\nbox.off 2 yes 3 - examples catalogue\n";
    let models = parse(text).unwrap();
    assert_eq!(models.len(), 2);
    let (cow, two) = (&models[0], &models[1]);
    assert_eq!(
        (cow.file, cow.parts, cow.watertight, cow.genus),
        ("cow.obj", 1, false, 0)
    );
    assert!(cow.catalogue && !cow.examples);
    assert_eq!(cow.bridged, Some(0.5));
    assert_eq!((two.parts, two.watertight, two.genus), (2, true, 3));
    assert_eq!(two.bridged, None);
    assert!(two.catalogue && two.examples);
}

#[test]
fn a_catalogue_line_it_cannot_read_is_named() {
    for (text, says) in [
        ("a.off 1 yes\n", "line 1: no genus"),
        ("# x\na.off one yes 0 -\n", "line 2: parts one"),
        ("a.off 1 maybe 0 -\n", "watertight maybe"),
        ("a.off 1 yes 0\n", "no bridged"),
        ("a.off 1 yes 0 lots\n", "bridged lots"),
        ("a.off 1 yes 0 - closed\n", "unknown tag closed"),
        ("a.off 1 yes 0 - examples examples\n", "tag examples twice"),
    ] {
        let e = parse(text).unwrap_err();
        assert!(e.contains(says), "{text:?}: {e}");
    }
}

#[test]
fn the_swapped_headings_of_table_1_are_undone() {
    // In every row of the printed table the "Ave." column exceeds the "Max" column; here
    // max >= mean >= min must hold.
    for r in TABLE_1 {
        assert!(r.min <= r.mean && r.mean <= r.max, "{}", r.model);
    }
}

#[test]
fn every_row_of_table_1_stands_on_a_shipped_model() {
    for r in TABLE_1 {
        assert!(models().join(r.file).is_file(), "{}: {}", r.model, r.file);
    }
}

#[test]
fn the_fast_tier_runs_every_test_crate_but_the_catalogue() {
    // `cargo test-fast` (.cargo/config.toml) names the crates one by one: a new test crate
    // belongs to a tier.
    let root = models().parent().unwrap().to_path_buf();
    let config = std::fs::read_to_string(root.join(".cargo/config.toml")).unwrap();
    let alias = config
        .lines()
        .find_map(|l| l.strip_prefix("test-fast = "))
        .expect("the test-fast alias");
    let words: Vec<&str> = alias.trim_matches('"').split_whitespace().collect();
    let mut fast: Vec<&str> = words
        .windows(2)
        .filter(|w| w[0] == "--test")
        .map(|w| w[1])
        .collect();
    fast.sort_unstable();
    assert!(words.contains(&"--lib"), "{alias}");
    let mut crates: Vec<String> = std::fs::read_dir(root.join("tests"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .filter(|name| name != "catalogue")
        .collect();
    crates.sort_unstable();
    assert_eq!(fast, crates);
}
