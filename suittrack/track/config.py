"""Tracker options: one small dataclass per stage (:mod:`~suittrack.track.sections`), nested in
:class:`TrackerConfig` (the ``tracker`` config group; ``suittrack/configs/tracker/default.yaml`` is tested equal to its
defaults, section for section).

``tracker.edges.mode``, ``tracker.search.range``, ...: :data:`RENAMED` maps every option of the former flat config
(``tracker.search_range``) to its place, and an old key is an error that names it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from suittrack import compiled
from suittrack.errors import SuitTrackError
from suittrack.track.sections import (
    CoarseConfig,
    CrossesConfig,
    EdgeConfig,
    LossConfig,
    OutlineConfig,
    RefindConfig,
    RefitConfig,
    SearchConfig,
    SiteConfig,
    SolveConfig,
    StartConfig,
)

__all__ = [
    "EdgeConfig",
    "SiteConfig",
    "SearchConfig",
    "SolveConfig",
    "CoarseConfig",
    "OutlineConfig",
    "LossConfig",
    "CrossesConfig",
    "RefindConfig",
    "RefitConfig",
    "StartConfig",
    "TrackerConfig",
    "SECTIONS",
    "RENAMED",
    "former_option",
]


SECTIONS: dict[str, type] = {
    "edges": EdgeConfig,
    "sites": SiteConfig,
    "search": SearchConfig,
    "solve": SolveConfig,
    "coarse": CoarseConfig,
    "outlines": OutlineConfig,
    "loss": LossConfig,
    "crosses": CrossesConfig,
    "refind": RefindConfig,
    "start": StartConfig,
    "refit": RefitConfig,
}
"""``tracker.<section>``: the stage configs, in the order of :class:`TrackerConfig`."""

RENAMED: dict[str, str] = {
    "line_width_px": "edges.line_width_px",
    "mask_size": "edges.mask_size",
    "edge_mode": "edges.mode",
    "orientations": "edges.orientations",
    "roi_margin_px": "edges.roi_margin_px",
    "threshold": "edges.threshold",
    "crease_margin": "sites.crease_margin",
    "cross_margin": "sites.cross_margin",
    "curve_step_m": "sites.curve_step_m",
    "min_cos": "sites.min_cos",
    "min_spacing_px": "sites.min_spacing_px",
    "spacing_fraction": "sites.spacing_fraction",
    "site_step_px": "sites.step_px",
    "site_choice": "search.choice",
    "mask_threshold": "search.mask_threshold",
    "mu": "search.mu",
    "search_range": "search.range",
    "damping": "solve.damping",
    "gn_iters": "solve.gn_iters",
    "max_step_rad": "solve.max_step_rad",
    "min_sigma_px": "solve.min_sigma_px",
    "prior": "solve.prior",
    "prior_weight": "solve.prior_weight",
    "ridge": "solve.ridge",
    "robust": "solve.robust",
    "rounds": "solve.rounds",
    "coarse_angle_deg": "coarse.angle_deg",
    "coarse_angle_step_deg": "coarse.angle_step_deg",
    "coarse_blur_px": "coarse.blur_px",
    "coarse_search": "coarse.enabled",
    "coarse_site_stride": "coarse.site_stride",
    "coarse_translation_m": "coarse.translation_m",
    "coarse_translation_step_m": "coarse.translation_step_m",
    "coarse_vertical_m": "coarse.vertical_m",
    "outline_blur_px": "outlines.blur_px",
    "outlines": "outlines.enabled",
    "outline_range": "outlines.range",
    "outline_step_m": "outlines.step_m",
    "outline_threshold": "outlines.threshold",
    "lost_good_fraction": "loss.good_fraction",
    "lost_residual_px": "loss.residual_px",
    "segment_min_sites": "loss.segment_min_sites",
    "lost_sigma_px": "loss.sigma_px",
}
"""Every option of the former flat ``TrackerConfig`` -> its place now (``search_range`` -> ``search.range``)."""


def former_option(key: str) -> str | None:
    """The error message for ``key``, a dotted option of the former flat config (``tracker.search_range``, with or
    without a leading ``+``), naming its place now; ``None`` for any other key."""
    section, _, name = key.lstrip("+").partition(".")
    if section != "tracker" or name not in RENAMED:
        return None
    return f"tracker.{name}: this option is now tracker.{RENAMED[name]} (the tracker's options are grouped by stage)"


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker options (the ``tracker`` config group): the stages' configs and the runtime options.

    Attributes:
        edges: :class:`EdgeConfig`, the edge maps and mask bank.
        sites: :class:`SiteConfig`, the site selection.
        search: :class:`SearchConfig`, the moving-edge search.
        solve: :class:`SolveConfig`, the Gauss-Newton update and the prediction.
        coarse: :class:`CoarseConfig`, the exhaustive search before the fine rounds.
        outlines: :class:`OutlineConfig`, the segments' outlines.
        loss: :class:`LossConfig`, the failure tests.
        crosses: :class:`CrossesConfig`, joint tracking of the grid's crosses.
        refind: :class:`RefindConfig`, a lost limb re-found by the sequence loop.
        start: :class:`StartConfig`, the wider search of a sequence's first frames.
        refit: :class:`RefitConfig`, the suit's dimensions re-estimated online (off by default).
        threads: intra-op threads of torch and OpenCV during each frame step (restored after it); 0 leaves them
            as they are. 1 is the default by measurement on 2 cores: on an idle machine 2 threads gain ~5 % at B=1, on
            a busy one they lose ~20x (2.2 s against 0.25 s a frame: the intra-op workers spin on a shared core).
        kernel_threads: threads of the compiled kernels' parallel loops (the coarse scores, the site selection, the
            mask responses, the thinning; numba's work queue, which does not spin on a busy core); 0: all cores,
            or one where the frame is small (``kernel_serial_below``).
        kernel_serial_below: with ``kernel_threads=0``, a frame of fewer curve samples x views x items than this
            runs its kernels on one thread: starting the parallel loops then costs more than they save (the rigid
            cylinder, 2768 samples in one view: 3.1-3.2 ms a frame on one thread against 3.6-12.4 ms on two, 2 cores,
            2026-12-24). 0: never.
        kernels: the hot loops' implementation: ``numba`` (the compiled CPU kernel of
            :mod:`suittrack.compiled`), ``torch`` (eager, any device) or ``auto`` (numba on the CPU where it
            imports, torch elsewhere). Both give the same results to float rounding.
    """

    edges: EdgeConfig = field(default_factory=EdgeConfig)
    sites: SiteConfig = field(default_factory=SiteConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    solve: SolveConfig = field(default_factory=SolveConfig)
    coarse: CoarseConfig = field(default_factory=CoarseConfig)
    outlines: OutlineConfig = field(default_factory=OutlineConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    crosses: CrossesConfig = field(default_factory=CrossesConfig)
    refind: RefindConfig = field(default_factory=RefindConfig)
    start: StartConfig = field(default_factory=StartConfig)
    refit: RefitConfig = field(default_factory=RefitConfig)
    threads: int = 1
    kernel_threads: int = 0
    kernel_serial_below: int = 10000
    kernels: str = "auto"

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> TrackerConfig:
        """From a nested (Hydra) mapping ``{edges: {mode: grey}, search: {range: 4}, threads: 1, ...}``.

        Raises:
            SuitTrackError: naming an unknown key and its section's valid keys, an option of the former flat
                config and its place now (``tracker.search_range`` -> ``tracker.search.range``), or a value out
                of range.
        """
        cfg = dict(cfg or {})
        top = [f.name for f in fields(cls) if f.name not in SECTIONS]
        for key in sorted(cfg, key=str):
            if key in SECTIONS and isinstance(cfg[key], Mapping):
                continue
            if key in top:
                continue
            if key in RENAMED:
                raise SuitTrackError(str(former_option(f"tracker.{key}")))
            if key in SECTIONS:
                raise SuitTrackError(
                    f"tracker.{key}: expected a section (a mapping) of "
                    f"{sorted(f.name for f in fields(SECTIONS[key]))}, got {cfg[key]!r}"
                )
            raise SuitTrackError(f"tracker: unknown option {key!r}; expected some of {sorted([*SECTIONS, *top])}")
        kwargs: dict[str, Any] = {k: v for k, v in cfg.items() if k in top}
        for section, kind in SECTIONS.items():
            kwargs[section] = _section(section, kind, cfg.get(section) or {})
        out = cls(**kwargs)
        _validate(out)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The nested mapping of the yaml (``{edges: {mode: ...}, ..., threads: 1}``, tuples as lists): what
        :meth:`from_dict` reads back to an equal config."""
        doc = asdict(self)
        doc["search"]["mu"] = list(doc["search"]["mu"])
        return doc

    def started(self) -> TrackerConfig:
        """This config with ``start``'s ranges in the coarse search and the edge maps' margin."""
        s = self.start
        coarse = {
            "translation_m": max(s.translation_m, self.coarse.translation_m),
            "angle_deg": max(s.angle_deg, self.coarse.angle_deg),
            "angle_step_deg": max(s.angle_step_deg, self.coarse.angle_step_deg),
            "vertical_m": max(s.vertical_m, self.coarse.vertical_m),
            "tilt": s.tilt or self.coarse.tilt,
        }
        return self.updated(
            {"coarse": coarse, "edges": {"roi_margin_px": max(s.roi_margin_px, self.edges.roi_margin_px)}}
        )

    def updated(self, changes: Mapping[str, Any] | None) -> TrackerConfig:
        """This config with the nested ``changes`` applied (``{"solve": {"prior": "none"}}``), checked as
        :meth:`from_dict` checks its mapping."""
        doc = self.to_dict()
        for key, value in dict(changes or {}).items():
            if key in SECTIONS and isinstance(value, Mapping):
                doc[key] = {**doc[key], **value}
            else:
                doc[key] = value
        return TrackerConfig.from_dict(doc)


def _section(name: str, kind: type, doc: Mapping[str, Any]) -> Any:
    """``kind(**doc)``; an unknown key is an error naming it and the section's keys."""
    names = [f.name for f in fields(kind)]
    unknown = sorted(set(doc) - set(names), key=str)
    if unknown:
        raise SuitTrackError(f"tracker.{name}: unknown option(s) {unknown}; expected some of {sorted(names)}")
    doc = dict(doc)
    if "mu" in doc:
        doc["mu"] = tuple(doc["mu"])
    return kind(**doc)


def _validate(cfg: TrackerConfig) -> None:
    """The checks of :meth:`TrackerConfig.from_dict` on the values (the keys are checked there)."""
    if cfg.search.choice not in ("strongest", "nearest"):
        raise SuitTrackError(f"tracker.search.choice: expected 'strongest' or 'nearest', got {cfg.search.choice!r}")
    if cfg.solve.prior not in ("constant_velocity", "none"):
        raise SuitTrackError(f"tracker.solve.prior: expected 'constant_velocity' or 'none', got {cfg.solve.prior!r}")
    compiled.backend.check(cfg.kernels)
    for name in ("threads", "kernel_threads", "kernel_serial_below"):
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise SuitTrackError(f"tracker.{name}: expected an integer >= 0, got {value!r}")
    if cfg.search.range < 1 or cfg.edges.orientations < 1 or cfg.solve.rounds < 1 or cfg.solve.gn_iters < 1:
        raise SuitTrackError("tracker: search.range, edges.orientations, solve.rounds and solve.gn_iters must be >= 1")
    st = cfg.start
    if st.frames < 0 or st.passes < 1 or min(st.angle_step_deg, st.position_step_m, st.height_step_m) <= 0:
        raise SuitTrackError(
            "tracker.start: frames must be >= 0, passes >= 1, angle_step_deg, position_step_m and height_step_m > 0"
        )
    if st.on_loss not in ("off", "predicted", "last", "both"):
        raise SuitTrackError(
            f"tracker.start.on_loss: expected 'off', 'predicted', 'last' or 'both', got {st.on_loss!r}"
        )
    r = cfg.refind
    if r.grid_deg <= 0 or r.hypotheses < 1 or r.max_calls < 0:
        raise SuitTrackError("tracker.refind: grid_deg must be > 0, hypotheses >= 1 and max_calls >= 0")
    f = cfg.refit
    if f.every < 1 or f.prior <= 0 or not 0 < f.max_change < 1 or f.min_change < 0:
        raise SuitTrackError("tracker.refit: every must be >= 1, prior > 0, max_change in (0, 1), min_change >= 0")
    x = cfg.crosses
    if (
        x.rounds < 0
        or x.max_offset < 0
        or x.correct_iters < 0
        or min(x.sigma_cross_px, x.sigma_tee_px, x.reject_px) <= 0
    ):
        raise SuitTrackError(
            "tracker.crosses: rounds, max_offset and correct_iters must be >= 0; sigma_cross_px, sigma_tee_px and "
            "reject_px > 0"
        )
