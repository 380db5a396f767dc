//! Local modification (paper 3.4, Fig. 18): chosen leaves of a built tree are sliced further by
//! the same slicing rule (2.2), whatever the termination condition (2.3) says; every other leaf
//! keeps its box to the bit, so the cage changes only where the new boxes meet the rest.
//!
//! The guards against endless splitting still apply to a refined node (the absolute
//! `min_voxels`, `min_length`, `max_depth`, `max_leaves`, and a node no plane splits); the share
//! guard (`min_share`, `min_fill`) does not, as it only decides how coarse the tree is. New
//! nodes get the next ids, after every node of the tree, with the parent and child links set.

use super::{Builder, Guard, ObbTree, Outcome, Rule, TreeError, TreeParams};
use crate::stages::voxel::Voxels;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Which leaves to slice further, and how deep (paper 3.4, Fig. 18). `Default` refines nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineParams {
    /// Tree ids of the leaves to refine (the `id` of the entries of `boxes` in the `--obbs`
    /// JSON). Default none.
    pub leaves: Vec<usize>,
    /// Also every leaf whose box centre lies in this axis-aligned box, `[lo, hi]`, in model
    /// coordinates (corners included). Default none.
    pub region: Option<[[f64; 3]; 2]>,
    /// Levels of slicing below each chosen leaf: 1 cuts it in two, 2 cuts both halves again,
    /// and so on (up to `2^depth` leaves, fewer where a guard refuses). Range [1, 16]. Default
    /// 1, the paper's one cut of Fig. 18.
    pub depth: usize,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            leaves: Vec::new(),
            region: None,
            depth: 1,
        }
    }
}

impl RefineParams {
    /// True when nothing is to be refined: the tree is left as built.
    pub fn is_empty(&self) -> bool {
        self.leaves.is_empty() && self.region.is_none()
    }

    /// Checks the depth and the region against their documented ranges.
    pub fn validate(&self) -> Result<(), TreeError> {
        if !(1..=16).contains(&self.depth) {
            return Err(TreeError::BadParam {
                name: "refine depth",
                value: self.depth as f64,
                range: "[1, 16]",
            });
        }
        if let Some([lo, hi]) = self.region {
            let finite = lo.iter().chain(&hi).all(|x| x.is_finite());
            if !finite || (0..3).any(|k| lo[k] > hi[k]) {
                return Err(TreeError::BadRegion { lo, hi });
            }
        }
        Ok(())
    }
}

/// A leaf that was refined: its id and the ids of the leaves it became.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefinedLeaf {
    /// Tree id of the leaf asked for (now an inner node).
    pub id: usize,
    /// Tree ids of the leaves below it, in id order.
    pub leaves: Vec<usize>,
}

/// A leaf that a guard kept from being refined, and which guard.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefusedLeaf {
    /// Tree id of the leaf asked for (still a leaf, as it was).
    pub id: usize,
    /// The guard that refused.
    pub guard: Guard,
}

/// What a refinement did (paper 3.4, Fig. 18).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Refinement {
    /// Levels asked for below each chosen leaf.
    pub depth: usize,
    /// Leaves of the tree before.
    pub leaves_before: usize,
    /// Leaves of the tree after.
    pub leaves_after: usize,
    /// The leaves refined, in id order.
    pub refined: Vec<RefinedLeaf>,
    /// The leaves asked for that a guard refused, in id order.
    pub refused: Vec<RefusedLeaf>,
}

impl ObbTree {
    /// Ids of the leaves whose box centre lies in the axis-aligned box `[lo, hi]` (model
    /// coordinates, corners included), in id order.
    pub fn leaves_in_region(&self, lo: [f64; 3], hi: [f64; 3]) -> Vec<usize> {
        self.leaves
            .iter()
            .copied()
            .filter(|&id| {
                let c = self.nodes[id].obb.center().to_array();
                (0..3).all(|k| lo[k] <= c[k] && c[k] <= hi[k])
            })
            .collect()
    }

    /// The leaves `refine` chooses, each once, in id order: an unknown id or a region without a
    /// leaf is an error that lists the leaves.
    pub fn chosen_leaves(&self, refine: &RefineParams) -> Result<Vec<usize>, TreeError> {
        refine.validate()?;
        let mut chosen = Vec::new();
        for &id in &refine.leaves {
            if !self.leaves.contains(&id) {
                return Err(TreeError::UnknownLeaf {
                    id,
                    leaves: self.leaves.clone(),
                });
            }
            chosen.push(id);
        }
        if let Some([lo, hi]) = refine.region {
            let inside = self.leaves_in_region(lo, hi);
            if inside.is_empty() {
                return Err(TreeError::NoLeafInRegion {
                    lo,
                    hi,
                    leaves: self.leaves.clone(),
                });
            }
            chosen.extend(inside);
        }
        chosen.sort_unstable();
        chosen.dedup();
        Ok(chosen)
    }
}

/// Slices the leaves `refine` chooses further by the slicing rule (paper 3.4, Fig. 18), `depth`
/// levels each, and returns the new tree with what was done. `tree` must have been built by
/// [`super::build_tree`] (or refined) from `voxels` and `vertices` with `params`; every leaf not
/// chosen keeps its box, voxels and vertices exactly, and new nodes are numbered after the
/// tree's. An unknown id or a region without a leaf is an input error listing the leaves.
pub fn refine_tree(
    voxels: &Voxels,
    vertices: &[DVec3],
    tree: &ObbTree,
    refine: &RefineParams,
    params: &TreeParams,
) -> Result<(ObbTree, Refinement), TreeError> {
    params.validate()?;
    let chosen = tree.chosen_leaves(refine)?;
    let slot = |id: usize| tree.leaves.iter().position(|&l| l == id);
    let foreign = tree.leaf_cells.len() != tree.leaves.len()
        || tree.leaf_vertices.len() != tree.leaves.len()
        || tree.nodes.is_empty()
        || chosen.iter().any(|&id| {
            let i = slot(id).expect("chosen among the leaves");
            tree.leaf_cells[i]
                .iter()
                .any(|&c| c as usize >= voxels.kinds.len())
                || tree.leaf_vertices[i]
                    .iter()
                    .any(|&v| v as usize >= vertices.len())
        });
    if foreign {
        return Err(TreeError::ForeignTree);
    }
    let solid_voxels = tree.leaf_cells.iter().map(Vec::len).sum();
    let mut builder = Builder::new(
        voxels,
        vertices,
        params,
        solid_voxels,
        tree.nodes.clone(),
        tree.leaves.len(),
    );
    let mut report = Refinement {
        depth: refine.depth,
        leaves_before: tree.leaves.len(),
        leaves_after: tree.leaves.len(),
        refined: Vec::new(),
        refused: Vec::new(),
    };
    for &id in &chosen {
        let i = slot(id).expect("chosen among the leaves");
        let (cells, verts) = (&tree.leaf_cells[i], &tree.leaf_vertices[i]);
        let node = &builder.nodes[id];
        let (obb, depth) = (node.obb, node.depth);
        let ex = builder.examine(cells, &obb);
        let halves = match refine.depth {
            1 => Rule::Last,
            k => Rule::Forced(k - 1),
        };
        let guard = match builder.stop(&obb, cells.len(), depth, &ex, true) {
            Some(Outcome::Guard { guard }) => Some(guard),
            Some(_) => unreachable!("a forced node passes over the termination condition"),
            None if builder.split(id, cells, verts, &ex, halves) => None,
            None => Some(Guard::Unsplittable),
        };
        if let Some(guard) = guard {
            report.refused.push(RefusedLeaf { id, guard });
            continue;
        }
        let first = builder.leaf_cells.len();
        builder.grow();
        let mut leaves: Vec<usize> = builder.leaf_cells[first..].iter().map(|l| l.0).collect();
        leaves.sort_unstable();
        report.refined.push(RefinedLeaf { id, leaves });
    }
    // The leaves not refined, exactly as they were, then the new ones: in id order.
    let mut kept: Vec<(usize, Vec<u32>, Vec<u32>, super::Obb)> = Vec::new();
    for (i, &id) in tree.leaves.iter().enumerate() {
        if builder.nodes[id].children.is_empty() {
            kept.push((
                id,
                tree.leaf_cells[i].clone(),
                tree.leaf_vertices[i].clone(),
                tree.boxes[i],
            ));
        }
    }
    for (id, cells, verts) in std::mem::take(&mut builder.leaf_cells) {
        let enlarged = builder.nodes[id].obb.scaled(params.enlarge);
        kept.push((id, cells, verts, enlarged));
    }
    kept.sort_by_key(|leaf| leaf.0);
    report.leaves_after = kept.len();
    let mut out = ObbTree {
        nodes: builder.nodes,
        leaves: Vec::with_capacity(kept.len()),
        boxes: Vec::with_capacity(kept.len()),
        leaf_cells: Vec::with_capacity(kept.len()),
        leaf_vertices: Vec::with_capacity(kept.len()),
    };
    for (id, cells, verts, obb) in kept {
        out.leaves.push(id);
        out.leaf_cells.push(cells);
        out.leaf_vertices.push(verts);
        out.boxes.push(obb);
    }
    Ok((out, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::tree::build_tree;
    use crate::testshapes::{boxes, voxelized};

    /// An L of two bars (6x1x1 along x, 1x5x1 along y), voxelized at 32 cells.
    fn l_tree() -> (Voxels, Vec<DVec3>, ObbTree) {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 0.0, 0.0], [1.0, 5.0, 1.0]),
        ]);
        let (voxels, vertices) = voxelized(&model, 32);
        let tree = build_tree(&voxels, &vertices, &TreeParams::default()).unwrap();
        (voxels, vertices, tree)
    }

    #[test]
    fn refining_one_leaf_keeps_every_other_box_to_the_bit() {
        let (voxels, vertices, tree) = l_tree();
        assert!(tree.leaves.len() >= 2, "the L has one box per arm");
        let target = tree.leaves[0];
        let refine = RefineParams {
            leaves: vec![target],
            ..Default::default()
        };
        let params = TreeParams::default();
        let (refined, report) = refine_tree(&voxels, &vertices, &tree, &refine, &params).unwrap();
        assert!(report.refused.is_empty(), "{report:?}");
        assert_eq!(report.refined.len(), 1);
        let new = &report.refined[0].leaves;
        assert_eq!(new.len(), 2, "one level cuts the leaf in two");
        assert!(
            new.iter().all(|&id| id >= tree.nodes.len()),
            "new ids are appended"
        );
        assert_eq!(refined.leaves.len(), tree.leaves.len() + 1);
        assert_eq!(refined.nodes[target].children, *new);
        for &id in new {
            assert_eq!(refined.nodes[id].parent, Some(target));
        }
        for (i, &id) in tree.leaves.iter().enumerate().skip(1) {
            let j = refined.leaves.iter().position(|&l| l == id).expect("kept");
            let (a, b) = (tree.boxes[i], refined.boxes[j]);
            let bits = |o: crate::obb::Obb| {
                (
                    o.lo.map(f64::to_bits),
                    o.hi.map(f64::to_bits),
                    o.axes.map(|a| a.to_array().map(f64::to_bits)),
                )
            };
            assert_eq!(bits(a), bits(b), "leaf {id}: its box changed");
            assert_eq!(
                tree.leaf_cells[i], refined.leaf_cells[j],
                "leaf {id}: its voxels changed"
            );
        }
        // The halves own the leaf's voxels and vertices between them.
        let (cells, verts): (usize, usize) = new.iter().fold((0, 0), |(c, v), &id| {
            (c + refined.nodes[id].voxels, v + refined.nodes[id].vertices)
        });
        assert_eq!(cells, tree.nodes[target].voxels);
        assert_eq!(verts, tree.nodes[target].vertices);
        // A refined tree can be refined again, two levels at once this time.
        let again = RefineParams {
            leaves: vec![new[0]],
            depth: 2,
            ..Default::default()
        };
        let (twice, report) = refine_tree(&voxels, &vertices, &refined, &again, &params).unwrap();
        let grown = report.refined.first().map_or(0, |r| r.leaves.len());
        assert!(
            report.refused.len() == 1 || (2..=4).contains(&grown),
            "{report:?}"
        );
        assert_eq!(twice.leaves.len(), report.leaves_after);
    }

    #[test]
    fn a_guard_refuses_a_refinement_and_the_tree_stays_as_it_was() {
        let (voxels, vertices, tree) = l_tree();
        let params = TreeParams {
            max_leaves: tree.leaves.len(),
            ..TreeParams::default()
        };
        let refine = RefineParams {
            leaves: vec![tree.leaves[0]],
            ..Default::default()
        };
        let (same, report) = refine_tree(&voxels, &vertices, &tree, &refine, &params).unwrap();
        assert_eq!(
            report.refused,
            [RefusedLeaf {
                id: tree.leaves[0],
                guard: Guard::MaxLeaves
            }]
        );
        assert!(report.refined.is_empty());
        assert_eq!(same.leaves, tree.leaves);
        assert_eq!(same.nodes.len(), tree.nodes.len());
        assert_eq!(
            same.nodes[tree.leaves[0]].outcome,
            tree.nodes[tree.leaves[0]].outcome
        );
    }

    #[test]
    fn unknown_ids_and_empty_regions_are_refused_with_the_leaves() {
        let (voxels, vertices, tree) = l_tree();
        let params = TreeParams::default();
        let unknown = RefineParams {
            leaves: vec![0],
            ..Default::default()
        };
        match refine_tree(&voxels, &vertices, &tree, &unknown, &params) {
            Err(TreeError::UnknownLeaf { id: 0, leaves }) => assert_eq!(leaves, tree.leaves),
            other => panic!("the root is no leaf: {other:?}"),
        }
        let far = RefineParams {
            region: Some([[100.0; 3], [101.0; 3]]),
            ..Default::default()
        };
        assert!(matches!(
            refine_tree(&voxels, &vertices, &tree, &far, &params),
            Err(TreeError::NoLeafInRegion { .. })
        ));
        let all = RefineParams {
            region: Some([[-1.0; 3], [7.0; 3]]),
            ..Default::default()
        };
        assert_eq!(tree.chosen_leaves(&all).unwrap(), tree.leaves);
        let inverted = RefineParams {
            region: Some([[1.0; 3], [0.0; 3]]),
            ..Default::default()
        };
        assert!(matches!(
            inverted.validate(),
            Err(TreeError::BadRegion { .. })
        ));
    }
}
