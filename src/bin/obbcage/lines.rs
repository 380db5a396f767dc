//! The lines printed for people, one per stage, on standard error (`--quiet` and `--json`
//! silence them).

use obbcage::stages::merge::MergeTest;
use obbcage::stages::metrics::Metrics;
use obbcage::stages::tree::Refinement;
use obbcage::stages::voxel::Holes;
use obbcage::{Cage, CageParams, Verification};
use std::path::Path;

/// The last line of a run: the cage written and its figures.
pub(crate) fn print_wrote(m: &Metrics, path: &Path, say: &impl Fn(String)) {
    say(format!("wrote     {}: {}", path.display(), figures(m)));
}

/// A cage's counts and Table 1's figures, as the last line of a run gives them.
pub(crate) fn figures(m: &Metrics) -> String {
    format!(
        "{} vertices, {} triangles; scaled distance max {:.4} mean {:.4}; volume ratio {}; bridged gaps {}{}",
        m.cage_vertices,
        m.cage_triangles,
        m.scaled_distance_max,
        m.scaled_distance_mean,
        m.volume_ratio.map_or_else(
            || format!(
                "n/a ({})",
                m.volume_ratio_reason
                    .as_deref()
                    .unwrap_or("the model bounds no volume")
            ),
            |r| format!("{r:.3}")
        ),
        m.bridged_gaps
            .map_or("n/a (the model has no gap)".to_string(), |b| format!(
                "{b:.3} of {} gap points",
                m.gap_points
            )),
        m.slab.map_or(String::new(), |s| format!(
            "; slab {:.3e} thick (the model {:.3e}), {:.3e} below and {:.3e} above it, clearance {:.3e}",
            s.thickness, s.model_thickness, s.below, s.above, s.clearance
        ))
    )
}

/// What the voxelize line adds when the grid was coarsened to stay under the cell cap.
pub(crate) fn coarsened(from: Option<f64>) -> String {
    from.map_or(String::new(), |s| {
        format!(" (coarsened from {s:.4}: that grid was over --max-cells)")
    })
}

/// What the voxelize line adds for an open model: its boundary loops and what was done.
pub(crate) fn holes(h: &Holes) -> String {
    match (h.boundary_loops, h.filled) {
        (0, _) => String::new(),
        (n, true) => format!(
            ", {n} boundary loop(s) filled ({} triangles, {} cells)",
            h.filled_triangles, h.filled_cells
        ),
        (n, false) => format!(", {n} boundary loop(s) left open (--no-fill-holes)"),
    }
}

pub(crate) fn print_voxelize(cage: &Cage, say: &impl Fn(String)) {
    let (i, t) = (&cage.info, &cage.timings);
    print_parts(cage, say);
    let grids = i.parts.as_ref().map_or(1, |p| p.clusters.len());
    // Several grids: the finest one's size, and the voxels counted over all.
    let (finest, in_all) = if grids > 1 {
        (format!("{grids} grids, the finest "), " in all")
    } else {
        (String::new(), "")
    };
    say(format!(
        "voxelize  {finest}{} x {} x {} cells of {:.4}{}: {} feature, {} inner{in_all}{}  ({:.3} s)",
        i.grid[0],
        i.grid[1],
        i.grid[2],
        i.voxel_size,
        coarsened(i.voxel_size_coarsened_from),
        i.feature_voxels,
        i.inner_voxels,
        holes(&i.holes),
        t.voxelize
    ));
}

/// The model's parts and how they were clustered, for a model of several parts.
pub(crate) fn print_parts(cage: &Cage, say: &impl Fn(String)) {
    let Some(p) = &cage.info.parts else {
        return;
    };
    if p.clusters.len() == 1 {
        say(format!("parts     {} parts, one grid", p.parts));
    } else {
        // The first clusters, then how many more: a model may have thousands.
        const SHOWN: usize = 6;
        let mut each: Vec<String> = p
            .clusters
            .iter()
            .take(SHOWN)
            .map(|c| {
                format!(
                    "{} part(s) on {:.4} voxels -> {} V",
                    c.parts, c.voxel_size, c.cage_vertices
                )
            })
            .collect();
        if p.clusters.len() > SHOWN {
            each.push(format!("{} more", p.clusters.len() - SHOWN));
        }
        say(format!(
            "parts     {} parts in {} clusters, one grid and cage each: {}",
            p.parts,
            p.clusters.len(),
            each.join("; ")
        ));
    }
    for why in p.clusters.iter().flat_map(|c| &c.merged) {
        say(format!("parts     {why}"));
    }
}

pub(crate) fn print_stages(cage: &Cage, params: &CageParams, say: &impl Fn(String)) {
    let (i, t, v) = (&cage.info, &cage.timings, &cage.verification);
    let guards = if i.guards_fired.is_empty() {
        "no guard fired".to_string()
    } else {
        let list: Vec<String> = i
            .guards_fired
            .iter()
            .map(|(g, n)| format!("{g:?} x{n}"))
            .collect();
        format!("guards fired: {}", list.join(", "))
    };
    say(format!(
        "tree      {} nodes, {} OBBs, {guards}  ({:.3} s)",
        i.tree_nodes, cage.metrics.obbs, t.tree
    ));
    if let Some(r) = &i.refinement {
        print_refine(r, t.refine, say);
    }
    let mr = &i.merge;
    let rejected = match params.merge.test {
        MergeTest::Ours => format!(
            "{} uncovered, {} overlap",
            mr.rejected_uncovered, mr.rejected_overlap
        ),
        MergeTest::Paper => format!(
            "{} model, {} other OBBs",
            mr.rejected_model, mr.rejected_other_obbs
        ),
    };
    say(format!(
        "merge     {} adjacent pairs, {} merges tried, {} kept, rejected: {} twisted, {rejected}  ({:.3} s)",
        mr.adjacent_pairs, mr.tried, mr.kept, mr.rejected_twisted, t.merge
    ));
    let h = &i.handles;
    say(format!(
        "handles   boxes genus {}, model genus {}: {} filler(s), boxes genus {} after  ({:.3} s)",
        h.boxes_genus, h.allowed_genus, h.fillers, h.boxes_genus_after, t.handles
    ));
    say(format!(
        "union     {} solid part(s), {} void(s) dropped, {} vertices{}  ({:.3} s)",
        i.solid_parts,
        i.voids_dropped,
        i.improve
            .as_ref()
            .map_or(cage.metrics.cage_vertices, |r| r.before.vertices),
        if i.repairs > 0 {
            format!(
                ", {} repair(s), {} merged solid(s) left",
                i.repairs, i.merged_solids
            )
        } else {
            String::new()
        },
        t.union
    ));
    if let Some(r) = &i.improve {
        say(format!(
            "improve   {} splits, {} collapses, {} flips, {} moves ({} refused by the guards); caps {} -> {}, needles {} -> {}, valence>{} {} -> {}, min angle {:.3} -> {:.3} deg, {} -> {} vertices  ({:.3} s)",
            r.splits, r.collapses, r.flips, r.moves,
            r.refused_splits + r.refused_collapses + r.refused_flips + r.refused_moves,
            r.before.caps, r.after.caps, r.before.needles, r.after.needles, params.improve.max_valence,
            r.before.high_valence, r.after.high_valence, r.before.min_angle_deg, r.after.min_angle_deg,
            r.before.vertices, r.after.vertices, t.improve
        ));
    }
    print_verify(v, t.verify, say);
}

/// The verdict of the exact checks and what each found.
pub(crate) fn print_verify(v: &Verification, seconds: f64, say: &impl Fn(String)) {
    let verdict = if v.passed() {
        "passed".to_string()
    } else {
        format!("FAILED: {}", v.failures().join(", "))
    };
    say(format!(
        "verify    {verdict} (closed {}, manifold {}, {} self-intersections, {} contacts, {:.2}% inside)  ({seconds:.3} s)",
        v.closed,
        v.manifold,
        v.self_intersecting_pairs,
        v.cage_model_pairs,
        100.0 * v.inside_fraction,
    ));
}

/// What the local modification (3.4, Fig. 18) did: the leaves refined into which, and refused.
fn print_refine(r: &Refinement, seconds: f64, say: &impl Fn(String)) {
    let ids = |ids: &mut dyn Iterator<Item = usize>| {
        ids.map(|id| id.to_string()).collect::<Vec<_>>().join(", ")
    };
    let refined: Vec<String> = r
        .refined
        .iter()
        .map(|l| format!("{} -> {}", l.id, ids(&mut l.leaves.iter().copied())))
        .collect();
    let refused = if r.refused.is_empty() {
        "none".to_string()
    } else {
        r.refused
            .iter()
            .map(|l| format!("{} ({:?})", l.id, l.guard))
            .collect::<Vec<_>>()
            .join(", ")
    };
    say(format!(
        "refine    {} leaf(s), {} level(s) each: {} -> {} OBBs; {}; refused: {refused}  ({seconds:.3} s)",
        r.refined.len() + r.refused.len(),
        r.depth,
        r.leaves_before,
        r.leaves_after,
        if refined.is_empty() { "none refined".to_string() } else { refined.join("; ") },
    ));
}
