"""Command-line scripts of ga-drive: each a thin main(argv) over library calls."""
