"""Reproduction of K. D. Harris, *Spatial Function in Animals and Robots* (PhD thesis, UCL).

Modules follow the thesis: ``sonar.model`` is chapter 8, ``mapping.bayes`` chapter 9,
``mapping.neural`` chapter 7, ``hippocampus`` chapter 6, ``mapping.leerecce`` section 4.5.
Units are metres, radians and seconds throughout.
"""

__version__ = "0.1.0"
SOFTWARE = f"thesis_lib {__version__}"
