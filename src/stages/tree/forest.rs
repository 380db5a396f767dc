//! Trees joined into a forest (ours): the trees of a model's clusters of parts, each built on
//! a grid of its own, as one tree of the whole model. Each tree is [`ObbTree::shifted`] to its
//! place among the forest's ids, then added with `+=`.

use super::{ObbTree, RefinedLeaf, Refinement, RefusedLeaf, TreeNode};
use std::ops::AddAssign;

/// Where one tree's node ids go in a forest: the nodes it had before any refinement (ids below
/// `base`) from `first` on, the nodes a refinement added from `first_added` on (every tree's
/// base nodes come first, then every tree's added nodes, in tree order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct NodeShift {
    /// Nodes the tree had before any refinement.
    pub(crate) base: usize,
    /// The forest id of the tree's first node.
    pub(crate) first: usize,
    /// The forest id of the first node a refinement added to the tree.
    pub(crate) first_added: usize,
}

impl NodeShift {
    /// The forest id of the tree's node `id`.
    pub(crate) fn id(&self, id: usize) -> usize {
        if id < self.base {
            self.first + id
        } else {
            self.first_added + id - self.base
        }
    }
}

impl TreeNode {
    /// This node with its id, parent and children shifted to the forest's ids.
    pub(crate) fn shifted(&self, by: &NodeShift) -> TreeNode {
        TreeNode {
            id: by.id(self.id),
            parent: self.parent.map(|p| by.id(p)),
            children: self.children.iter().map(|&c| by.id(c)).collect(),
            ..self.clone()
        }
    }
}

impl ObbTree {
    /// This tree as a part of a forest over the whole model: its node ids shifted by `by`, its
    /// leaves' vertices indexing the model through `vertices` (the model vertex of each of the
    /// tree's), and no `leaf_cells` (they index the tree's own grid).
    pub(crate) fn shifted(&self, by: &NodeShift, vertices: &[u32]) -> ObbTree {
        ObbTree {
            nodes: self.nodes.iter().map(|n| n.shifted(by)).collect(),
            leaves: self.leaves.iter().map(|&l| by.id(l)).collect(),
            boxes: self.boxes.clone(),
            leaf_cells: Vec::new(),
            leaf_vertices: self
                .leaf_vertices
                .iter()
                .map(|vs| vs.iter().map(|&v| vertices[v as usize]).collect())
                .collect(),
        }
    }
}

impl AddAssign<ObbTree> for ObbTree {
    /// Adds `other`'s nodes (shifted to ids this tree does not use) among this tree's, in id
    /// order, and its leaves after this tree's.
    fn add_assign(&mut self, other: ObbTree) {
        self.nodes.extend(other.nodes);
        self.nodes.sort_by_key(|n| n.id);
        self.leaves.extend(other.leaves);
        self.boxes.extend(other.boxes);
        self.leaf_cells.extend(other.leaf_cells);
        self.leaf_vertices.extend(other.leaf_vertices);
    }
}

impl Refinement {
    /// This refinement with its leaves' ids shifted to a forest's.
    pub(crate) fn shifted(&self, by: &NodeShift) -> Refinement {
        Refinement {
            depth: self.depth,
            leaves_before: self.leaves_before,
            leaves_after: self.leaves_after,
            refined: self
                .refined
                .iter()
                .map(|l| RefinedLeaf {
                    id: by.id(l.id),
                    leaves: l.leaves.iter().map(|&i| by.id(i)).collect(),
                })
                .collect(),
            refused: self
                .refused
                .iter()
                .map(|l| RefusedLeaf {
                    id: by.id(l.id),
                    guard: l.guard,
                })
                .collect(),
        }
    }
}

impl AddAssign<Refinement> for Refinement {
    /// Adds another tree's refinement (shifted to this forest's ids): its leaves counted, its
    /// refined and refused leaves after this one's; the depth stays this one's.
    fn add_assign(&mut self, other: Refinement) {
        self.leaves_before += other.leaves_before;
        self.leaves_after += other.leaves_after;
        self.refined.extend(other.refined);
        self.refused.extend(other.refused);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_puts_base_nodes_and_added_nodes_apart() {
        // A tree of 3 base nodes and 2 added ones, second in a forest whose base nodes are 10
        // and whose first tree added 4.
        let by = NodeShift {
            base: 3,
            first: 7,
            first_added: 14,
        };
        let ids: Vec<usize> = (0..5).map(|id| by.id(id)).collect();
        assert_eq!(ids, [7, 8, 9, 14, 15]);
    }
}
