stages:
  environments:
    cmd: thesis env render --figures reports/figures/environments --table data/derived/environments.csv
    deps:
      - data/raw/environments
      - thesis_lib/world.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/errors.py
      - thesis_lib/paths.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/plotting.py
      - thesis_lib/cli.py
      - thesis_lib/commands/env.py
    outs:
      - reports/figures/environments:
          cache: false
      - data/derived/environments.csv:
          cache: false
