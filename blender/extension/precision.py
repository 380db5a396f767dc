"""Mesh Deform's grid and the clearance a cage needs at a precision (no bpy here: the tests
and the docs use it as it is).

Blender's Mesh Deform bind (`harmonic_coordinates_bind`) lays a cubic grid of 2^P + 2 cells a
side over the cage's bounding box: the box made cubic on its longest side L, padded by 2.1
cells each way. A cell is then L (2^P + 2.2) / ((2^P - 2) (2^P + 2)): 3.4% of L at precision
5, 1.6% at 6. Model vertices nearer the cage than about a cell get the boundary cells'
interpolation, and a similarity of the cage moves them off its exact image (docs/blender.md).
The extension therefore keeps the cage one cell away from the model at the precision it binds
at (operators.cage_with_clearance: obbcage's cage of the model grown along its normals).
"""

from __future__ import annotations

# The precision "Generate Cage and Bind" prefers where its bind is quick. Ours, from the table
# in docs/blender.md: with the cage one cell away, 5 and 6 both put 100% of the shipped models'
# vertices within 1e-3 of a similarity's image; 6's cell is half 5's, so its cages are
# tighter (volume ratios 1.86-2.62 against 2.27-3.51, the octopus 6.9 against 12.5), and its
# binds take ten to a hundred times as long (3-43 s against 0.2-1.6 s on two busy cores). 7
# took 172 s to bind the horse.
PREFERRED_PRECISION = 6
# Blender's bind solves a sparse system over the grid cells inside the cage; its time grows
# faster than their count. Above this many cells (estimated, at the preferred precision) the
# bind takes one precision less. Ours, from the table: homer (estimated 15,400 cells) bound at
# 6 in 3.0 s; the models estimated over it took 7-43 s at 6, and 0.2-1.6 s at 5 (the estimate
# misses the octopus: 5,400 cells, 7.3 s).
MAX_BIND_CELLS = 16_000
# The estimate takes the cage's volume as this many times the model's (the rule's cages at 6
# had volume ratios of 1.86-2.62, the octopus' 6.9).
CAGE_VOLUME_RATIO = 2.0


def cell_size(longest_side: float, precision: int) -> float:
    """The width of one of Mesh Deform's grid cells for a cage whose bounding box's longest
    side is `longest_side`, at `precision` (Blender's 2..10)."""
    n = 2 ** precision
    return longest_side * (n + 2.2) / ((n - 2) * (n + 2))


def clearance_for(model_longest_side: float, precision: int) -> float:
    """The clearance (in model units) that keeps the cage one grid cell from the model at
    `precision`. The cage's box is the model's grown by the clearance on each side, so the
    cell is solved for with that box: c = k (L + 2c)."""
    k = cell_size(1.0, precision)
    return k * model_longest_side / (1.0 - 2.0 * k)


def estimated_cells(model_volume: float, model_longest_side: float, precision: int) -> float:
    """About how many of Mesh Deform's grid cells a cage one cell from the model holds."""
    c = clearance_for(model_longest_side, precision)
    cell = cell_size(model_longest_side + 2.0 * c, precision)
    return CAGE_VOLUME_RATIO * model_volume / cell ** 3


def choose(model_volume: float, model_longest_side: float) -> int:
    """The precision to bind at: the preferred one, or one less where the bind would be slow."""
    if estimated_cells(model_volume, model_longest_side, PREFERRED_PRECISION) <= MAX_BIND_CELLS:
        return PREFERRED_PRECISION
    return PREFERRED_PRECISION - 1
