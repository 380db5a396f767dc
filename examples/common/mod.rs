//! What the examples share: the models they run on and the median they report. Each example
//! uses what it needs of it.
#![allow(dead_code)]

/// The test catalogue's models (`tests/catalogue.rs`), with the paper's dino after Homer.
/// They are read from `../shared/models` unless an example is given `--models DIR`.
pub const MODELS: &[&str] = &[
    "homer.off",
    "dino_decimated.off",
    "tsttorusmodel.off",
    "octopus.off",
    "horse.off",
    "armadillo.obj",
    "fertility.off",
    "cow.obj",
    "spot.obj",
    "elephant.obj",
    "bunny.off",
    "dancer2_decimated.off",
    "eight.off",
];

/// The shared models folder beside this checkout.
pub fn shared_models() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models")
}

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
