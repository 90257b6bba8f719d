"""The workspace's geometry, before any field: obstacle edges packed for the kernels (workspace),
their spatial index (spatial), and the exact free region with the reference shortest path
(optimum)."""
