stages:
  environments:
    cmd: thesis env render --figures reports/figures/environments --table data/derived/environments.csv
    deps:
      - data/raw/environments
      - thesis_lib/world.py
      - thesis_lib/plotting.py
      - thesis_lib/commands/env.py
    params:
      - environments
    outs:
      - reports/figures/environments:
          cache: false
      - data/derived/environments.csv:
          cache: false
