"""Planning core: parameters, one step, walks, legs and stability (numpy and scipy only)."""
