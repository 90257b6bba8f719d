"""Scoring parameter rows, whatever the model: navigate (navigator), measure the paths (metrics),
and the pymoo Problem over them (problem)."""
