//! What the tests that drive the `obbcage` binary share: the binary, the shipped models, a
//! scratch folder per test, and a run.
#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_obbcage");

/// A model shipped in `models/`.
pub fn repo_model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(name)
}

/// A fresh empty directory for one test of one test crate, removed with all it holds when the
/// test ends (passed or failed), so that test runs leave nothing behind in the system's temporary
/// folder.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

pub fn scratch(test: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!(
        "obbcage-{}-{}-{test}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// Runs the binary in `dir` with `args`, to the end.
pub fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The names in `dir`, sorted.
pub fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The lines of standard error that are errors (`obbcage: error: ...`).
pub fn error_lines(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.starts_with("obbcage: error:"))
        .map(str::to_string)
        .collect()
}

/// The OBJ text of the bounding box of the mesh at `path`, grown by a tenth of its size on
/// every side, oriented outward: a cage of 8 vertices that holds the mesh.
pub fn box_around(path: &Path) -> String {
    let mesh = obbcage::io::read_mesh(path).unwrap();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in mesh.positions() {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let pad: Vec<f64> = (0..3).map(|k| 0.1 * (hi[k] - lo[k])).collect();
    let mut text = String::new();
    for i in 0..8 {
        let c = |k: usize| {
            if i >> k & 1 == 0 {
                lo[k] - pad[k]
            } else {
                hi[k] + pad[k]
            }
        };
        text += &format!("v {} {} {}\n", c(0), c(1), c(2));
    }
    text + "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n"
}
