"""The version of the ga-drive distribution, written once: ``pyproject.toml`` reads it.

``ga_drive_env.__version__`` and ``planners.__version__`` import it, so a run from a checkout
reports the checkout's version, not that of whichever ga-drive is installed.
"""

__version__ = "0.1.0"
