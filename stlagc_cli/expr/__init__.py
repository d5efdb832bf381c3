"""The lowered expression IR: vectorised numpy evaluation with exact gradients, and the float path for small teams."""
