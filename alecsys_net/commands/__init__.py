"""Sub-commands of the `alecsys` CLI."""
