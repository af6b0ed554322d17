"""The tracker: the frame step (:class:`Tracker`) built from one module per stage."""

from suittrack.track.config import TrackerConfig
from suittrack.track.prediction import pose_difference
from suittrack.track.tracker import Tracker
from suittrack.track.types import STATUS_LOST, STATUS_OK, FrameResult, TrackResult, TrackState

__all__ = [
    "Tracker",
    "TrackerConfig",
    "TrackState",
    "FrameResult",
    "TrackResult",
    "STATUS_OK",
    "STATUS_LOST",
    "pose_difference",
]
