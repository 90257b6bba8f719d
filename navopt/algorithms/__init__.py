"""Optimisers of the field parameters: the paper's binary GA, SA and HGSA (one engine,
`annealing.BinaryAnnealingGA`), the shared stall termination, and the built-in plugins."""
