"""highway-env's roads as our Track, and a highway-env env seen through our observation and info."""
