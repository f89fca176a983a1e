"""Roads: the CHS centreline (:class:`Track`), its sources (CSV, built-in urban lap)."""

from ga_drive_env.tracks.track import Track, load_track

__all__ = ["Track", "load_track"]
