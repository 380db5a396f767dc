//! The paper's Table 1 (Xian, Lin, Gao 2012, section 4), as data, and the models of the
//! repository's `models/` that stand for its models.
//!
//! The table's "Ave." and "Max" headings are swapped (in every row the column headed "Ave." is
//! the larger), so [`PaperRow::max`] holds its middle distance column and [`PaperRow::mean`]
//! its last. Its times were measured on a 2.6 GHz Core 2 in one thread, with VC++ 2008.

/// One row of Table 1 and the file that stands for its model here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// The model as the paper names it, with its figure.
    pub model: &'static str,
    /// Our stand-in, a file of `models/`.
    pub file: &'static str,
    /// How the stand-in differs (from `models/SOURCES.md`).
    pub note: &'static str,
    /// The paper's model's vertices.
    pub vertices: usize,
    /// The paper's cage's vertices.
    pub cage_vertices: usize,
    /// The paper's boxes (the tree's leaves).
    pub obbs: usize,
    /// The smallest distance of a cage vertex to the model, scaled (over the diagonal of the
    /// initial box).
    pub min: f64,
    /// The mean scaled distance of the cage vertices.
    pub mean: f64,
    /// The largest scaled distance of a cage vertex.
    pub max: f64,
    /// The paper's time, seconds.
    pub seconds: f64,
    /// The termination thresholds the paper used for this row (3.5, Fig. 12): eta...
    pub eta: f64,
    /// ... and varsigma.
    pub varsigma: f64,
    /// For a point-cloud row (3.3, Fig. 10): the model is this many points sampled from the
    /// surface of `file` (`obbcage::sample::surface_points`, seed 1), the paper's point count.
    pub cloud_points: Option<usize>,
}

impl PaperRow {
    /// The name of the row's model: the file, or the file and the cloud sampled from it.
    pub fn key(&self) -> String {
        match self.cloud_points {
            Some(n) => format!("{} ({n} points)", self.file),
            None => self.file.to_string(),
        }
    }
}

const fn row(
    model: &'static str,
    file: &'static str,
    note: &'static str,
    counts: [usize; 3],
    [min, mean, max, seconds]: [f64; 4],
    [eta, varsigma]: [f64; 2],
) -> PaperRow {
    PaperRow {
        model,
        file,
        note,
        vertices: counts[0],
        cage_vertices: counts[1],
        obbs: counts[2],
        min,
        mean,
        max,
        seconds,
        eta,
        varsigma,
        cloud_points: None,
    }
}

const DEFAULT: [f64; 2] = [0.75, 0.5];

/// Table 1, in the paper's order. The 149 671-point octopus of Fig. 10 is a point cloud that no
/// public source has: its row samples as many points from the catalogue octopus.
pub const TABLE_1: &[PaperRow] = &[
    PaperRow {
        cloud_points: Some(149_671),
        ..row(
            "Octopus (Fig. 10)",
            "octopus.off",
            "points sampled from it",
            [149_671, 163, 28],
            [0.0007, 0.036, 0.115, 1082.3],
            DEFAULT,
        )
    },
    row(
        "Octopus (Fig. 1)",
        "octopus.off",
        "other resolution",
        [5059, 204, 48],
        [0.0008, 0.043, 0.120, 1040.1],
        DEFAULT,
    ),
    row(
        "Woman (Fig. 11)",
        "polygirl.off",
        "substitute figure",
        [25172, 78, 15],
        [0.007, 0.059, 0.130, 332.5],
        DEFAULT,
    ),
    row(
        "Horse (Fig. 12b)",
        "horse.off",
        "other resolution",
        [5560, 53, 7],
        [0.004, 0.070, 0.144, 45.7],
        [0.75, 0.3],
    ),
    row(
        "Horse (Fig. 12d)",
        "horse.off",
        "other resolution",
        [5560, 111, 11],
        [0.002, 0.053, 0.140, 69.1],
        [0.8, 0.6],
    ),
    row(
        "Dino (Fig. 13)",
        "dino.off",
        "other resolution, 2 non-manifold edges",
        [5903, 74, 10],
        [0.003, 0.028, 0.058, 76.4],
        DEFAULT,
    ),
    row(
        "Homer (Fig. 14)",
        "homer.off",
        "same model",
        [5103, 64, 12],
        [0.008, 0.069, 0.132, 44.7],
        DEFAULT,
    ),
    row(
        "Shark (Fig. 15)",
        "shark_b.off",
        "other resolution, open",
        [4820, 80, 13],
        [0.004, 0.045, 0.106, 43.8],
        DEFAULT,
    ),
    row(
        "Dancer (Fig. 16)",
        "dancer2_decimated.off",
        "other resolution",
        [2396, 43, 8],
        [0.001, 0.019, 0.047, 20.0],
        DEFAULT,
    ),
    row(
        "Torus (Fig. 17)",
        "torus.stl",
        "substitute torus",
        [5566, 32, 8],
        [0.052, 0.057, 0.063, 21.5],
        DEFAULT,
    ),
];
