"""Mapping methods (chapters 4.5, 7, 9), the free-space grid, planning and map quality."""
