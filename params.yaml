# Parameters of the pipeline, grouped per stage. The thesis's values are the defaults in
# the library's parameter dataclasses; what is here sets the experiments' sizes and seeds.
