"""highway-env's roads as our Track, and its scenes as a ``gymnasium.Env`` (HighwayBridgeEnv)."""

from ga_drive_env.highway.bridge import BridgeConfig
from ga_drive_env.highway.env import HighwayBridgeEnv

__all__ = ["BridgeConfig", "HighwayBridgeEnv"]
