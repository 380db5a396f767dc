"""Mesh Deform's grid and the clearance a cage needs at a precision (no bpy here: the tests
and the docs use it as it is).

Blender's Mesh Deform bind (`harmonic_coordinates_bind`) lays a cubic grid of 2^P + 2 cells a
side over the cage's bounding box: the box made cubic on its longest side L, padded by 2.1
cells each way. A cell is then L (2^P + 2.2) / ((2^P - 2) (2^P + 2)): 3.4% of L at precision
5, 1.6% at 6. Model vertices nearer the cage than about a cell get the boundary cells'
interpolation, and a similarity of the cage moves them off its exact image (docs/blender.md).
The extension therefore keeps the cage one cell away from the model at the chosen precision.
"""

from __future__ import annotations

# The precision "Generate Cage and Bind" prefers. Ours, from the table in docs/blender.md: at 5
# thin parts (a horse's legs) are one or two cells across and 84-97% of the vertices follow a
# similarity within 1e-3; at 6, 97.5-100%; 7 took Blender 170 s to bind the horse.
PREFERRED_PRECISION = 6
# Blender's bind solves one sparse system over the grid cells inside the cage, once per cage
# vertex; its time grows faster than the cell count. Above this many cells (estimated, at the
# preferred precision) the bind falls back to one precision less. Ours, from the table: the
# models estimated under it bound at 6 in 2-12 s on two busy cores, those over it in 9-45 s.
MAX_BIND_CELLS = 30_000
# The estimate takes the cage's volume as this many times the model's (the rule's cages had
# volume ratios of 1.8-2.5, the octopus' 5.3).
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
