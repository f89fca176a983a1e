"""Command-line entry points (``ga-drive-evaluate``, ``ga-drive-train``, ``ga-drive-benchmark``)."""
