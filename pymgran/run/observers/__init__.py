"""Run observers (OpenMM-style reporters): each says how often it wants a sample
(``interval``, in samples of the scene's sample clock) and whether it needs the
bed; the runner reads the state once per sample for every observer that is due.
``observe`` returns a reason to stop, or None. What no observer asks for is never read.
"""

from .base import Observer
from .forces import ForceRecorder
from .frames import FrameCapture
from .freeze import BedFreezer
from .guard import StabilityGuard
from .progress import ProgressObserver
from .reach import BedReach
from .rest import RestDetector
from .track import TrackRecorder

__all__ = [
    "BedFreezer",
    "BedReach",
    "ForceRecorder",
    "Observer",
    "FrameCapture",
    "StabilityGuard",
    "ProgressObserver",
    "RestDetector",
    "TrackRecorder",
]
