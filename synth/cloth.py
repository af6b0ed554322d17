"""Cloth slip: the printed grid slides and stretches over the body by a smooth field that changes with the pose
(``render.cloth_slip_mm``), while the ground-truth model (``body.json``, ``gt.npz`` crosses) stays the un-slipped one.

On each segment the displacement of the print is a tangential field over the surface coordinates ``(h, phi)``:
``d(h, phi; q) = w(v) sum_m a_m(q) B_m(phi, v)``, two components (along the bone and around it, surface metres), with
the low-frequency basis ``B = (1, cos phi, sin phi, cos(pi v))`` (``v`` the normalised height), the window
``w(v) = sin(pi v)`` that holds the print at the segment's ends, and coefficients linear in the pose features
``(1, sin q_j, cos q_j)`` of every joint angle through a fixed random matrix per segment (seeded). Each frame the
field is scaled so that its RMS over all the crosses is exactly ``cloth_slip_mm``; its pattern changes with the pose.

It is rendered by moving the texture coordinates: a mesh vertex at ``(h, phi)`` samples the print at
``(h, phi) - d``, so a cross at ``c`` appears near ``c + d(c)``.
"""

from __future__ import annotations

import numpy as np

from suittrack.body.skeleton import Skeleton
from suittrack.body.suit import Suit

__all__ = ["ClothSlip"]

_BASIS = 4  # 1, cos phi, sin phi, cos(pi v)


class ClothSlip:
    """The pose-driven slip field of a suit (module docstring).

    Args:
        suit: the rendered suit (its segments' shapes and grids).
        skeleton: the body's chain (which DOFs are joint angles).
        slip_mm: RMS displacement of the crosses, millimetres.
        seed: seeds the per-segment coefficient matrices.
    """

    def __init__(self, suit: Suit, skeleton: Skeleton, slip_mm: float, seed: int) -> None:
        self.suit, self.slip_m = suit, float(slip_mm) / 1000.0
        self.first_angle = int(skeleton.root_dof)
        n_feat = 1 + 2 * (len(skeleton.dof_names) - self.first_angle)
        rng = np.random.default_rng([seed, 7])
        self.matrices = [rng.standard_normal((2 * _BASIS, n_feat)) for _ in suit.segments]
        self._crosses = []  # per segment: (h, phi) of its crosses, each (R * M,)
        for seg in suit.segments:
            hh, pp = np.meshgrid(seg.grid.rings, seg.grid.meridians, indexing="ij")
            self._crosses.append((hh.ravel(), pp.ravel()))

    def _features(self, pose: np.ndarray) -> np.ndarray:
        q = np.asarray(pose, float)[self.first_angle :]
        return np.concatenate([[1.0], np.sin(q), np.cos(q)])

    def _raw(self, s: int, coeffs: np.ndarray, h: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Unscaled field of segment ``s`` at ``(h, phi) (N,)``: ``(N, 2)`` (along the bone, around it)."""
        lo, hi = self.suit.segments[s].shape.h_range
        v = np.clip((h - lo) / (hi - lo), 0.0, 1.0)
        basis = np.stack([np.ones_like(phi), np.cos(phi), np.sin(phi), np.cos(np.pi * v)], -1)  # (N, 4)
        field = np.stack([basis @ coeffs[:_BASIS], basis @ coeffs[_BASIS:]], -1)
        return field * np.sin(np.pi * v)[:, None]

    def _scaled_coeffs(self, pose: np.ndarray) -> list[np.ndarray]:
        """Per segment, the coefficients ``(2 * 4,)`` at ``pose``, scaled to the asked RMS over all crosses."""
        f = self._features(pose)
        coeffs = [A @ f for A in self.matrices]
        d = np.concatenate([self._raw(s, c, *self._crosses[s]) for s, c in enumerate(coeffs)])
        rms = float(np.sqrt((d**2).sum(-1).mean()))
        return [c * (self.slip_m / rms) for c in coeffs] if rms > 0 else coeffs

    def cross_displacements(self, pose: np.ndarray) -> np.ndarray:
        """Tangential displacement of every cross at ``pose (D,)``, in the order of ``suit.crosses()``.

        Returns:
            ``(C, 2)`` surface metres (along the bone, around it); RMS of the norms = ``slip_mm / 1000``.
        """
        coeffs = self._scaled_coeffs(pose)
        return np.concatenate([self._raw(s, c, *self._crosses[s]) for s, c in enumerate(coeffs)])

    def slipped_crosses(self, pose: np.ndarray) -> np.ndarray:
        """Local positions of the slipped crosses at ``pose (D,)``: ``(C, 3)``, each in its segment's frame."""
        coeffs, out = self._scaled_coeffs(pose), []
        for s, c in enumerate(coeffs):
            h, phi = self._crosses[s]
            dh, dphi = self._surface_to_params(s, h, phi, self._raw(s, c, h, phi))
            out.append(self.suit.segments[s].shape.surface(h + dh, phi + dphi)[0])
        return np.concatenate(out)

    def _surface_to_params(
        self, s: int, h: np.ndarray, phi: np.ndarray, d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Surface metres ``d (N, 2)`` at ``(h, phi)`` as changes of ``h`` and ``phi``."""
        _, _, t_phi, t_h = self.suit.segments[s].shape.surface(h, phi)
        return d[:, 0] / np.linalg.norm(t_h, axis=-1), d[:, 1] / np.linalg.norm(t_phi, axis=-1)

    def texture_coords(self, pose: np.ndarray, uvs: list[np.ndarray]) -> list[np.ndarray]:
        """Each segment's mesh texture coordinates moved by the field at ``pose (D,)`` (module docstring).

        Args:
            uvs: per segment, the mesh's ``(N, 2)`` texture coordinates (``u = phi / 2 pi``, ``v`` the normalised
                height, as :func:`synth.mesh.segment_mesh`; the caps' ``(0, 0)`` stay where they are).

        Returns:
            Per segment ``(N, 2)`` float64.
        """
        out = []
        for s, (c, uv) in enumerate(zip(self._scaled_coeffs(pose), uvs)):
            lo, hi = self.suit.segments[s].shape.h_range
            phi, h = 2 * np.pi * uv[:, 0], lo + uv[:, 1] * (hi - lo)
            dh, dphi = self._surface_to_params(s, h, phi, self._raw(s, c, h, phi))
            out.append(np.stack([uv[:, 0] - dphi / (2 * np.pi), uv[:, 1] - dh / (hi - lo)], -1))
        return out
