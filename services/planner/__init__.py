"""Plans on costmaps and drives the holonomic base to a goal pose."""
