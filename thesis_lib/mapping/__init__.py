"""Mapping methods (chapters 4.5, 7, 9), the free-space grid, planning and map quality."""

#: the mapping methods a map file may name (docs/formats.md), in the CLI's order; defined
#: here, with no imports, so that the command line can list them without loading numpy
METHODS = ("bayes", "leerecce", "neural", "limcho", "elfes")
