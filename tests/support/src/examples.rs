//! What the examples share: their command line, the models they load and the median they report
//! (the models they run are [`crate::catalogue::examples`]). Each example uses what it needs of
//! it.

use crate::models;
use std::path::PathBuf;

/// The median (the mean of the middle two for an even count); NaN for none.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The options every example takes, and the models they pick.
pub struct Options {
    /// `--runs N`: runs per model, at least 1.
    pub runs: usize,
    /// `--models DIR`: where the models are (default [`models`]).
    pub dir: PathBuf,
    /// `--only NAME`: only the models whose file name starts with NAME.
    pub only: Option<String>,
}

impl Options {
    /// Parses the command line: `--runs`, `--models` and `--only`, and hands every other flag
    /// and its value to `other`, which returns false for a flag it does not know. An unknown
    /// flag or a missing value stops the example with `usage`.
    pub fn parse(runs: usize, usage: &str, mut other: impl FnMut(&str, String) -> bool) -> Options {
        let mut options = Options {
            runs,
            dir: models(),
            only: None,
        };
        let mut args = std::env::args().skip(1);
        while let Some(flag) = args.next() {
            let value = args
                .next()
                .unwrap_or_else(|| panic!("{flag} needs a value; use {usage}"));
            match flag.as_str() {
                "--runs" => options.runs = value.parse().expect("--runs N"),
                "--models" => options.dir = value.into(),
                "--only" => options.only = Some(value),
                _ if other(&flag, value) => {}
                _ => panic!("unknown argument {flag}; use {usage}"),
            }
        }
        options.runs = options.runs.max(1);
        options
    }

    /// Whether `--only` lets the model `file` through.
    pub fn selected(&self, file: &str) -> bool {
        !self.only.as_deref().is_some_and(|o| !file.starts_with(o))
    }

    /// Reads the model `file`, or prints a row saying why it cannot be read.
    pub fn load(&self, file: &str) -> Option<obbcage::mesh::Mesh> {
        match obbcage::io::read_mesh(&self.dir.join(file)) {
            Ok(m) => Some(m),
            Err(e) => {
                println!("{file:<22} cannot load: {e}");
                None
            }
        }
    }
}
