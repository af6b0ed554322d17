"""The model's crosses: the table built once per body, and their projections, visibility and local lattice at a
predicted pose (what :mod:`suittrack.track.cross_labels` matches the detections against)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from suittrack.body.project import project_frames
from suittrack.body.suit import Suit
from suittrack.body.visibility import ShapeTable
from suittrack.geometry.camera import Cameras

__all__ = ["CrossTable", "PredictedCrosses", "predict_crosses"]


@dataclass
class CrossTable:
    """The model's crosses, built once per body: :meth:`Suit.crosses` with the grid's index arithmetic.

    Attributes:
        local: ``(C, 3)`` segment-local positions; normal: ``(C, 3)`` outward unit normals (torch, of the dtype and
            device asked for).
        segment, ring, meridian: ``(C,)`` int64 numpy labels; rings: ``(S,)`` rings per segment; meridians: ``(S,)``
            meridians per segment; first: ``(S,)`` index of each segment's first cross (crosses ordered by segment,
            ring, meridian).
        steps: ``(C, 2, 2)`` int64 indices of the crosses one ring back and forth ``[:, 0]`` and one meridian back and
            forth ``[:, 1]`` (-1 past the end rings; meridians wrap round).
    """

    local: torch.Tensor
    normal: torch.Tensor
    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    rings: np.ndarray
    meridians: np.ndarray
    first: np.ndarray
    steps: np.ndarray

    @staticmethod
    def from_suit(suit: Suit, dtype: torch.dtype = torch.float32, device: torch.device | str = "cpu") -> CrossTable:
        """The table of ``suit``'s crosses."""
        c = suit.crosses()
        rings = np.array([len(s.grid.rings) for s in suit.segments])
        mers = np.array([len(s.grid.meridians) for s in suit.segments])
        first = np.concatenate([[0], np.cumsum(rings * mers)[:-1]])
        seg, ring, mer = c["segment"], c["ring"], c["meridian"]

        def at(r, m):
            return first[seg] + r * mers[seg] + m % mers[seg]

        steps = np.stack(
            [
                np.stack(
                    [np.where(ring > 0, at(ring - 1, mer), -1), np.where(ring < rings[seg] - 1, at(ring + 1, mer), -1)],
                    1,
                ),
                np.stack([at(ring, mer - 1), at(ring, mer + 1)], 1),
            ],
            axis=1,
        )

        def t(a):
            return torch.as_tensor(a, dtype=dtype, device=device)

        return CrossTable(t(c["local"]), t(c["normal"]), seg, ring, mer, rings, mers, first, steps)

    def index(self, segment: np.ndarray, ring: np.ndarray, meridian: np.ndarray) -> np.ndarray:
        """Cross indices ``(*)`` of labels ``(*)``, meridians taken round; -1 where the ring is not on the grid."""
        inside = (ring >= 0) & (ring < self.rings[segment])
        return np.where(
            inside, self.first[segment] + ring * self.meridians[segment] + meridian % self.meridians[segment], -1
        )


@dataclass
class PredictedCrosses:
    """The model's crosses projected at a predicted pose.

    Attributes:
        pix: ``(B, V, C, 2)`` float64 projections; visible: ``(B, V, C)`` bool facing the camera and not hidden;
        lattice: ``(B, V, C, 2, 2)`` float64 projected steps ``[..., 0, :]`` to the next ring and ``[..., 1, :]`` to
        the next meridian (one-sided at the end rings).
    """

    pix: np.ndarray
    visible: np.ndarray
    lattice: np.ndarray


def predict_crosses(
    table: CrossTable,
    frames: torch.Tensor,
    cameras: Cameras,
    shapes: ShapeTable,
    min_cos: float = 0.1,
) -> PredictedCrosses:
    """Project the model's crosses under segment transforms ``frames (B, S, 4, 4)`` into every view.

    Args:
        table: the crosses; cameras: the rig (``V`` views); shapes: the suit's solids for the occlusion test.
        min_cos: predicted crosses must face the camera at this cosine (and no segment may hide them).

    Returns:
        Projections, visibility and the local lattice steps, as float64 numpy.
    """
    cams = cameras.to(device=frames.device, dtype=frames.dtype)
    proj = project_frames(frames, cams, table.segment, table.local, table.normal, shapes, min_cos=min_cos)
    pix_np = proj.pix.detach().double().cpu().numpy()
    visible = proj.seen.cpu().numpy()
    st = table.steps
    lattice = np.empty((*pix_np.shape[:-1], 2, 2))
    for a in range(2):
        back, fwd = st[:, a, 0], st[:, a, 1]
        lo = np.where(back >= 0, back, np.arange(len(st)))
        hi = np.where(fwd >= 0, fwd, np.arange(len(st)))
        span = np.where((back >= 0) & (fwd >= 0), 2.0, 1.0)
        lattice[..., a, :] = (pix_np[..., hi, :] - pix_np[..., lo, :]) / span[:, None]
    return PredictedCrosses(pix_np, visible, lattice)
