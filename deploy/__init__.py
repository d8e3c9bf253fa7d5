"""Deploy: YAML fleet topologies and the launcher."""
