"""Demonstrations (load / validate / make / import) and, later, the adjacency graph and high-level buffer."""
