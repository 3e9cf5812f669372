"""Planning core: parameters, one step, walks, legs and stability (numpy, scipy, numba)."""
