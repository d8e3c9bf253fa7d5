"""CF worker processes: each holds one slice of a classifier population."""
