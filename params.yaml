# Parameters of the pipeline, grouped per stage. The thesis's values are the defaults in
# the library's parameter dataclasses; what is here overrides them for `dvc repro`.
environments:
  resolution: 0.1   # m, free-space map cells (4.5.4)
