//! Plots of the minimum cross-section function f (paper 2.2, Fig. 4) at a model's first splits:
//! for each node down to `--depth` (default 1: the root and its two halves) and each local axis
//! of its box, the raw samples of f, the smoothed curve, its local minima and maxima, and the
//! cut the slicing rule chose, with its jump.
//!
//! ```text
//! cargo run --release --example fplot [-- --profile paper|ours|both --only NAME --depth D
//!                                          --models DIR --out DIR]
//! ```
//!
//! Writes `DIR/fplot.NAME.PROFILE.png` (default `docs/`) for Homer and the horse, and prints what
//! each plot shows (the cut, its jump, T1 and T2) as text. The samples, the curve, the extrema
//! and the cut come from the library's slicing code (`obbcage::stages::tree::slicing::
//! node_sections`, which measures f as the tree does), and the PNG from its preview writer; this
//! file only draws.
//!
//! Reading a plot: one row per node, one panel per local axis (0 the longest). Grey dots: the
//! raw samples (voxel counts); blue: the smoothed curve; green and orange squares: its interior
//! minima and its maxima; pink: the planes where a cut would leave too few voxels on one side
//! (`min_share`), where no cut is taken. The red line is the chosen cut, the thick red bar at
//! its minimum the jump (from the minimum up to the maximum it is measured against). A panel's
//! y axis runs from 0 to the largest raw sample (its label); its x axis is the position along
//! the axis, relative to the box centre, in model units (its two ends labelled).

use glam::DVec3;
use obbcage::stages::tree::slicing::{node_sections, AxisSections, NodeSections};
use obbcage::stages::tree::{build_tree, Outcome};
use obbcage::{CageParams, Voxelized};
use std::path::PathBuf;

use obbcage_support::examples::Options;
use obbcage_support::plot::{Canvas, Rgb, WHITE};

const USAGE: &str = "cargo run --release --example fplot [-- --profile paper|ours|both --only NAME --depth D --models DIR --out DIR]";

/// The models plotted: Homer (the paper's own file) and the horse.
const PLOTTED: &[&str] = &["homer.off", "horse.off"];

// Layout, in pixels.
const PANEL_W: i64 = 420;
const PANEL_H: i64 = 200;
const GAP: i64 = 16;
const ROW_LABEL: i64 = 26;
const AXIS_LABEL: i64 = 18;
const HEADER: i64 = 70;
const TEXT_SCALE: i64 = 2;

const PANEL_BG: Rgb = [246, 246, 246];
const FRAME: Rgb = [150, 150, 150];
const TEXT: Rgb = [30, 30, 30];
const RAW: Rgb = [140, 140, 140];
const SMOOTH: Rgb = [30, 80, 200];
const MINIMUM: Rgb = [20, 150, 40];
const MAXIMUM: Rgb = [230, 130, 0];
const NO_CUT: Rgb = [250, 222, 226];
const CUT: Rgb = [215, 20, 30];

fn main() {
    let mut profiles = vec!["paper", "ours"];
    let mut depth = 1usize;
    let mut out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs");
    let options = Options::parse(1, USAGE, |flag, value| match flag {
        "--profile" => {
            profiles = match value.as_str() {
                "paper" => vec!["paper"],
                "ours" => vec!["ours"],
                "both" => vec!["paper", "ours"],
                _ => panic!("--profile paper|ours|both; use {USAGE}"),
            };
            true
        }
        "--depth" => {
            depth = value.parse().expect("--depth D");
            true
        }
        "--out" => {
            out = value.into();
            true
        }
        _ => false,
    });
    for &file in PLOTTED.iter().filter(|f| options.selected(f)) {
        let Some(model) = options.load(file) else {
            continue;
        };
        let name = file.rsplit_once('.').map_or(file, |(stem, _)| stem);
        for &profile in &profiles {
            let params = if profile == "paper" {
                CageParams::paper()
            } else {
                CageParams::ours()
            };
            let voxelized = Voxelized::new(&model, &params.voxel).expect("the model voxelizes");
            let vertices: Vec<DVec3> = model
                .positions()
                .iter()
                .map(|&p| DVec3::from_array(p))
                .collect();
            let voxels = voxelized.voxels();
            let tree = build_tree(voxels, &vertices, &params.tree).expect("the tree builds");
            let nodes: Vec<NodeSections> = tree
                .nodes
                .iter()
                .filter(|n| n.depth <= depth)
                .map(|n| node_sections(voxels, &vertices, &tree, &params.tree, n.id).unwrap())
                .collect();
            println!(
                "{file}, {profile} profile: voxel {:.4}, {} nodes, {} leaves",
                voxels.size,
                tree.nodes.len(),
                tree.leaves.len()
            );
            for s in &nodes {
                describe(s, &tree.nodes[s.node].outcome);
            }
            let title = format!(
                "{} - {} PROFILE - F(X) AT THE FIRST SPLITS (VOXEL {:.4})",
                file.to_uppercase(),
                profile.to_uppercase(),
                voxels.size
            );
            let image = plot(&title, &nodes, &tree.nodes);
            let path = out.join(format!("fplot.{name}.{profile}.png"));
            image.write_png(&path).expect("the plot is written");
            println!("wrote {}", path.display());
        }
    }
}

/// One line per node and axis: what its plot shows.
fn describe(s: &NodeSections, outcome: &Outcome) {
    let what = match s.cut {
        Some(c) => match c.jump {
            Some((sample, jump)) => format!(
                "cut across axis {} at {:+.4} (minimum at sample {sample}, jump {jump:.0})",
                c.axis, c.position
            ),
            None => format!(
                "cut across axis {} at the barycentre {:+.4}",
                c.axis, c.position
            ),
        },
        None => format!("leaf ({outcome:?})"),
    };
    println!(
        "  node {:>2}: T1 {:.3}, T2 {:.3}; {what}",
        s.node, s.t1, s.t2
    );
    for (k, a) in s.axes.iter().enumerate() {
        let max = a.raw.iter().cloned().fold(0.0, f64::max);
        let minima: Vec<String> = a
            .minima
            .iter()
            .map(|m| format!("{}:{:.0}+{:.0}", m.sample, m.value, m.jump))
            .collect();
        println!(
            "      axis {k}: {} samples, max f {max:.0}, minima (sample:f+jump) {}",
            a.raw.len(),
            if minima.is_empty() {
                "none".to_string()
            } else {
                minima.join(" ")
            }
        );
    }
}

/// The picture: a header with the title and a legend, then one row of three panels per node.
fn plot(title: &str, nodes: &[NodeSections], tree: &[obbcage::stages::tree::TreeNode]) -> Canvas {
    let width = GAP + 3 * (PANEL_W + GAP);
    let row = ROW_LABEL + PANEL_H + AXIS_LABEL + GAP;
    let height = HEADER + nodes.len() as i64 * row;
    let mut c = Canvas::new(width as usize, height as usize, WHITE);
    text(&mut c, GAP, 10, title, TEXT);
    legend(&mut c, GAP, 40);
    for (r, s) in nodes.iter().enumerate() {
        let top = HEADER + r as i64 * row;
        let node = &tree[s.node];
        let state = match node.outcome {
            Outcome::SplitAtJump { .. } => "SPLIT AT A JUMP",
            Outcome::SplitAtBarycentre { .. } => "SPLIT AT THE BARYCENTRE",
            Outcome::Terminated => "LEAF: T1 > ETA AND T2 > VARSIGMA",
            Outcome::Guard { .. } => "LEAF: A GUARD STOPPED IT",
            Outcome::RefineDepthReached => "LEAF",
        };
        text(
            &mut c,
            GAP,
            top + 4,
            &format!(
                "NODE {} (DEPTH {}, {} VOXELS): T1 {:.2}, T2 {:.2}, {state}",
                s.node, node.depth, node.voxels, s.t1, s.t2
            ),
            TEXT,
        );
        for (k, axis) in s.axes.iter().enumerate() {
            let left = GAP + k as i64 * (PANEL_W + GAP);
            let cut = s.cut.filter(|c| c.axis == k);
            panel(&mut c, left, top + ROW_LABEL, k, axis, cut);
        }
    }
    c
}

/// Text at the plots' scale.
fn text(c: &mut Canvas, x: i64, y: i64, text: &str, colour: Rgb) {
    c.text(x, y, text, TEXT_SCALE, colour);
}

/// A filled square of side `2 r + 1` centred at (x, y).
fn square(c: &mut Canvas, x: i64, y: i64, r: i64, colour: Rgb) {
    c.fill(x - r, y - r, 2 * r + 1, 2 * r + 1, colour);
}

/// The smoothed curve's line, two pixels thick.
fn thick_line(c: &mut Canvas, a: (i64, i64), b: (i64, i64), colour: Rgb) {
    c.line(
        (a.0 as f64, a.1 as f64),
        (b.0 as f64, b.1 as f64),
        2,
        colour,
    );
}

fn legend(c: &mut Canvas, x: i64, y: i64) {
    let mut x = x;
    let mut item = |c: &mut Canvas, label: &str, draw: &dyn Fn(&mut Canvas, i64, i64)| {
        draw(c, x, y + 7);
        text(c, x + 20, y, label, TEXT);
        x += 20 + label.len() as i64 * 6 * TEXT_SCALE + 18;
    };
    item(c, "RAW F", &|c, x, y| square(c, x + 7, y, 2, RAW));
    item(c, "SMOOTHED", &|c, x, y| {
        thick_line(c, (x, y), (x + 14, y), SMOOTH)
    });
    item(c, "MINIMA", &|c, x, y| square(c, x + 7, y, 3, MINIMUM));
    item(c, "MAXIMA", &|c, x, y| square(c, x + 7, y, 3, MAXIMUM));
    item(c, "NO CUT HERE", &|c, x, y| {
        c.fill(x, y - 6, 14, 13, NO_CUT)
    });
    item(c, "CUT, JUMP", &|c, x, y| {
        c.fill(x + 6, y - 7, 3, 15, CUT);
    });
}

/// One axis of one node.
fn panel(
    c: &mut Canvas,
    left: i64,
    top: i64,
    k: usize,
    a: &AxisSections,
    cut: Option<obbcage::stages::tree::slicing::Cut>,
) {
    let (w, h) = (PANEL_W, PANEL_H);
    c.fill(left, top, w, h, PANEL_BG);
    let n = a.raw.len();
    let max = a.raw.iter().cloned().fold(1.0, f64::max);
    let (x0, x1) = (a.positions[0], a.positions[n - 1]);
    let span = if x1 > x0 { x1 - x0 } else { 1.0 };
    let px = |x: f64| left + 4 + (((x - x0) / span) * (w - 9) as f64).round() as i64;
    let py = |v: f64| top + h - 4 - ((v / max).clamp(0.0, 1.0) * (h - 9) as f64).round() as i64;
    // A plane's band reaches halfway to its neighbours, so that bands of neighbours touch.
    let mid = |j: usize, k: usize| 0.5 * (a.positions[j.min(n - 1)] + a.positions[k.min(n - 1)]);
    for (j, &ok) in a.cuttable.iter().enumerate() {
        if !ok {
            let from = if j == 0 { left } else { px(mid(j - 1, j)) };
            let to = if j + 1 == n {
                left + w
            } else {
                px(mid(j, j + 1)) + 1
            };
            c.fill(from, top, to - from, h, NO_CUT);
        }
    }
    for (j, &v) in a.raw.iter().enumerate() {
        square(c, px(a.positions[j]), py(v), 1, RAW);
    }
    for j in 1..n {
        thick_line(
            c,
            (px(a.positions[j - 1]), py(a.smooth[j - 1])),
            (px(a.positions[j]), py(a.smooth[j])),
            SMOOTH,
        );
    }
    for m in &a.minima {
        square(c, px(a.positions[m.sample]), py(m.value), 3, MINIMUM);
    }
    for &j in &a.maxima {
        square(c, px(a.positions[j]), py(a.smooth[j]), 3, MAXIMUM);
    }
    if let Some(cut) = cut {
        let x = px(cut.position.clamp(x0, x1));
        c.fill(x, top, 1, h, CUT);
        if let Some((sample, jump)) = cut.jump {
            let v = a.smooth[sample];
            let (ya, yb) = (py(v + jump), py(v));
            c.fill(px(a.positions[sample]) - 2, ya, 5, yb - ya + 1, CUT);
        }
    }
    c.frame(left, top, w, h, FRAME);
    let name = ["AXIS 0 (LONGEST)", "AXIS 1", "AXIS 2 (SHORTEST)"][k];
    text(c, left + 6, top + 6, name, TEXT);
    let label = format!("MAX {max:.0}");
    text(
        c,
        left + w - 6 - label.len() as i64 * 6 * TEXT_SCALE,
        top + 6,
        &label,
        TEXT,
    );
    text(c, left, top + h + 3, &format!("{x0:+.2}"), TEXT);
    let end = format!("{x1:+.2}");
    text(
        c,
        left + w - end.len() as i64 * 6 * TEXT_SCALE,
        top + h + 3,
        &end,
        TEXT,
    );
    if let Some(cut) = cut {
        let label = match cut.jump {
            Some((_, jump)) => format!("CUT {:+.2}, JUMP {jump:.0}", cut.position),
            None => format!("CUT {:+.2} (BARYCENTRE)", cut.position),
        };
        let x = left + (w - label.len() as i64 * 6 * TEXT_SCALE) / 2;
        text(c, x, top + h + 3, &label, CUT);
    }
}
