"""Roads: the CHS centreline (:class:`Track`), its fit, files and quality gate."""

from ga_drive_env.tracks.fitting import FitReport
from ga_drive_env.tracks.quality import QualityGate
from ga_drive_env.tracks.track import Track, load_track

__all__ = ["FitReport", "QualityGate", "Track", "load_track"]
