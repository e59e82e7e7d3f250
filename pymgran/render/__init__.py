"""Rendering of recorded runs (a states file, never a live engine): frames, MP4s, stills.

- :mod:`.view` :class:`View` (window -> pixels, y up); :mod:`.camera` fixed
  views and :func:`follow` (a window following the intruder);
- :mod:`.record` :func:`as_record`; :mod:`.look` colours and styles;
- :mod:`.raster` :func:`rasterize`, :func:`render_frame`, drawing with
  :mod:`.discs` (beads), :mod:`.cells` (walls) and :mod:`.text` (overlay);
- :mod:`.video` :func:`write_mp4`, :func:`render_video`, :func:`probe`;
- :mod:`.montage` :func:`difference_montage`, :func:`snapshot_strip`, :func:`save_png`;
- :mod:`.outputs` :func:`~.outputs.render_outputs`, what ``pymgran run`` / ``render`` write.
- :mod:`.track_plot` :func:`~.track_plot.track_figure`: a run's track.png, from its track.npz
  (the one drawing here not made from frames).
"""

from ..run.states import Record
from .camera import default_view, follow, intruder_track
from .look import DEFAULT_LOOK, BeadStyle, Look
from .montage import difference_montage, save_png, snapshot_strip
from .raster import rasterize, render_frame
from .record import as_record
from .text import draw_overlay
from .video import VideoInfo, iter_frames, probe, render_video, write_mp4
from .view import View

__all__ = [
    "BeadStyle",
    "DEFAULT_LOOK",
    "Look",
    "Record",
    "VideoInfo",
    "View",
    "as_record",
    "default_view",
    "difference_montage",
    "draw_overlay",
    "follow",
    "intruder_track",
    "iter_frames",
    "probe",
    "rasterize",
    "render_frame",
    "render_video",
    "save_png",
    "snapshot_strip",
    "write_mp4",
]
