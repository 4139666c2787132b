"""Static wall layouts of the ant arenas: HIRO's U-maze blocks and HRAC's gather walls, as :class:`WallBox` lists.

A wall is a static box (centre ``pos``, half-sizes ``size``, MuJoCo's box convention); :mod:`hrlfd.envs.ant_arena`
turns each into a geom the ant collides with.

* U-maze (HIRO, Nachum et al. 2018, github.com/tensorflow/models research/efficient-hrl ``maze_env.py``,
  ``'Maze'``): the centre of cell (i, j) is ``(j·s − x_r, i·s − y_r)`` with ``s`` the size scaling and
  ``(x_r, y_r) = (j_r·s, i_r·s)`` the robot cell, so the ant starts at the origin; a wall cell is a box of
  half-sizes ``(s/2, s/2, h·s/2)`` centred at height ``h·s/2``.
* Gather (HRAC, Zhang et al. 2020, github.com/trzhang0116/HRAC ``envs/gather_env.py``): four walls at distance
  ``r + 1`` from the origin (``r`` the activity range, 10), half-sizes ``(r + 1.5, 0.5, 1)``, centred at z = 0.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

#: HIRO's ``'Maze'`` structure (row 0 is the row of smallest y; ``'r'`` is the robot's start cell, free).
U_MAZE: tuple[tuple[int | str, ...], ...] = (
    (1, 1, 1, 1, 1),
    (1, "r", 0, 0, 1),
    (1, 1, 1, 0, 1),
    (1, 0, 0, 0, 1),
    (1, 1, 1, 1, 1),
)
MAZE_SIZE_SCALING = 8.0
MAZE_HEIGHT = 0.5
#: gather: objects on the even grid of [−r, r), walls at ±(r + 1).
GATHER_ACTIVITY_RANGE = 10.0


@dataclasses.dataclass(frozen=True)
class WallBox:
    """A static box wall: centre ``pos`` and half-sizes ``size`` (MuJoCo's box convention), both (x, y, z)."""

    name: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]

    def contains_xy(self, xy: Sequence[float], margin: float = 0.0) -> bool:
        """Whether the point ``xy`` lies in the wall's footprint grown by ``margin`` on every side."""
        return all(abs(float(xy[k]) - self.pos[k]) <= self.size[k] + margin for k in range(2))


def _robot_cell(structure: Sequence[Sequence[int | str]]) -> tuple[int, int]:
    for i, row in enumerate(structure):
        for j, c in enumerate(row):
            if c == "r":
                return i, j
    raise ValueError("maze structure has no robot cell 'r'")


def maze_cell_center(
    i: int, j: int, structure: Sequence[Sequence[int | str]] = U_MAZE, scaling: float = MAZE_SIZE_SCALING
) -> tuple[float, float]:
    """World (x, y) of the centre of cell (row i, column j): ``(j·s − j_r·s, i·s − i_r·s)``, robot cell at 0."""
    ri, rj = _robot_cell(structure)
    return (j - rj) * scaling, (i - ri) * scaling


def maze_walls(
    structure: Sequence[Sequence[int | str]] = U_MAZE,
    scaling: float = MAZE_SIZE_SCALING,
    height: float = MAZE_HEIGHT,
) -> tuple[WallBox, ...]:
    """One box per wall cell (value 1) of ``structure``: half-sizes ``(s/2, s/2, h·s/2)`` at ``z = h·s/2``.

    For the U-maze (s = 8, h = 0.5) these are 8×8×4 blocks; the free cells are centred at (0,0), (8,0), (16,0),
    (16,8), (16,16), (8,16), (0,16), i.e. the free area is [−4, 20]² minus the block x ∈ [−4, 12], y ∈ [4, 12].
    """
    walls = []
    for i, row in enumerate(structure):
        for j, c in enumerate(row):
            if c == 1:
                x, y = maze_cell_center(i, j, structure, scaling)
                walls.append(
                    WallBox(
                        f"block_{i}_{j}",
                        (x, y, height / 2 * scaling),
                        (0.5 * scaling, 0.5 * scaling, height / 2 * scaling),
                    )
                )
            elif c not in (0, "r"):
                raise ValueError(
                    f"unsupported maze cell {c!r} at ({i}, {j}); only 0, 1 and 'r' are static cells"
                )
    return tuple(walls)


def gather_walls(activity_range: float = GATHER_ACTIVITY_RANGE) -> tuple[WallBox, ...]:
    """The four gather walls at ``±(r + 1)``, half-sizes ``(r + 1.5, 0.5, 1)`` (HRAC: ±11, 11.5 × 0.5 × 1)."""
    d = activity_range + 1.0
    long = d + 0.5
    return (
        WallBox("wall1", (0.0, -d, 0.0), (long, 0.5, 1.0)),
        WallBox("wall2", (0.0, d, 0.0), (long, 0.5, 1.0)),
        WallBox("wall3", (-d, 0.0, 0.0), (0.5, long, 1.0)),
        WallBox("wall4", (d, 0.0, 0.0), (0.5, long, 1.0)),
    )
