# The whole reproduction: `dvc repro` (or `make repro`). Every stage's command is a `thesis`
# subcommand; outputs are committed to git (cache: false) so the results can be read on any
# git host, and a second `dvc repro` changes nothing.
stages:
  environments:
    cmd: thesis env render --figures reports/figures/environments --table data/derived/environments.csv
    deps:
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/env.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/world.py
    outs:
      - reports/figures/environments:
          cache: false
      - data/derived/environments.csv:
          cache: false

  # ---- chapter 8 -------------------------------------------------------------------------
  # the calibration session of 8.2 in the model world (echoes drawn from the thesis's published
  # model): what a fit recovers from its own simulator (chapter 8's model-world claims)
  calibration:
    cmd: thesis simulate calibration --world model --out data/raw/calibration --seed ${calibration.seed} --quiet
    deps:
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - calibration
    outs:
      - data/raw/calibration:
          cache: false
  # the same session in the physical world (issue 18: sonar/physics.py, the default world), with
  # the thesis's 19.2 mm transducer and a smaller one: chapter 8's models tested against
  # acoustics; the first is the calibration every mapper's sensor model is fitted to
  calibration_physical:
    cmd: thesis simulate calibration --world physical --out data/raw/calibration-physical --seed ${calibration.seed} --quiet
    deps:
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - calibration.seed
    outs:
      - data/raw/calibration-physical:
          cache: false
  calibration_physical_r15:
    cmd: thesis simulate calibration --world physical --sonar radius=${calibration.small_radius} --out data/raw/calibration-physical-r15 --seed ${calibration.seed} --quiet
    deps:
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - calibration.seed
      - calibration.small_radius
    outs:
      - data/raw/calibration-physical-r15:
          cache: false
  sensor_model:
    cmd: thesis fit-sensor data/raw/calibration-physical --out data/derived/sensor_model.json --quiet
    deps:
      - data/raw/calibration-physical
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/fit_sensor.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/real.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/fit.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - data/derived/sensor_model.json:
          cache: false
  ch8_notebook:
    cmd: thesis notebook run 01_ch8_sensor_model
    deps:
      - notebooks/01_ch8_sensor_model.ipynb
      - data/raw/calibration
      - data/raw/calibration-physical
      - data/raw/calibration-physical-r15
      - data/derived/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/notebook.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch8.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch8.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/notebooks_run.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/fit.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - reports/figures/ch8:
          cache: false
      - reports/notebooks/01_ch8_sensor_model.ipynb:
          cache: false
      - reports/notebooks/01_ch8_sensor_model.html:
          cache: false
      - reports/metrics/ch8.json:  # the full claims; `dvc metrics show` reads reports/headline
          cache: false

  # ---- the robot's runs and their localisation (4.5, 9.4.2, 9.4.3) ----------------------
  runs:
    foreach: [empty, walls, columns]
    do:
      cmd: thesis simulate runs --env ${item} --steps ${runs.steps} --seed ${runs.seed} --world physical --out data/raw/runs --quiet
      deps:
        - data/raw/environments/${item}.json
        - thesis_lib/__init__.py
        - thesis_lib/cli.py
        - thesis_lib/commands/__init__.py
        - thesis_lib/commands/_simulate_calibration.py
        - thesis_lib/commands/simulate.py
        - thesis_lib/errors.py
        - thesis_lib/geometry.py
        - thesis_lib/jsonio.py
        - thesis_lib/mapping/__init__.py
        - thesis_lib/mapping/grid.py
        - thesis_lib/outputs.py
        - thesis_lib/paths.py
        - thesis_lib/precision.py
        - thesis_lib/robot/__init__.py
        - thesis_lib/robot/arne.py
        - thesis_lib/robot/explore.py
        - thesis_lib/robot/runs.py
        - thesis_lib/robot/units.py
        - thesis_lib/sonar/__init__.py
        - thesis_lib/sonar/calibration.py
        - thesis_lib/sonar/model.py
        - thesis_lib/sonar/physics.py
        - thesis_lib/sonar/simulate.py
        - thesis_lib/sonar/worlds.py
        - thesis_lib/trace.py
        - thesis_lib/world.py
      params:
        - runs.steps
        - runs.seed
      outs:
        - data/raw/runs/${item}:
            cache: false
  runs_mixed:
    cmd: thesis simulate runs --env mixed --steps ${ch7.steps} --seed ${ch7.seed} --world physical --out data/raw/runs --quiet
    deps:
      - data/raw/environments/mixed.json
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch7.steps
      - ch7.seed
    outs:
      - data/raw/runs/mixed:
          cache: false
  localise:
    foreach: [empty, walls, columns]
    do:
      cmd: for f in data/raw/runs/${item}/*.jsonl; do thesis localise "$f" --out data/derived/localised/${item}/$(basename "$f") --quiet || exit 1; done
      deps:
        - data/raw/runs/${item}
        - thesis_lib/__init__.py
        - thesis_lib/cli.py
        - thesis_lib/commands/__init__.py
        - thesis_lib/commands/localise.py
        - thesis_lib/errors.py
        - thesis_lib/geometry.py
        - thesis_lib/jsonio.py
        - thesis_lib/mapping/__init__.py
        - thesis_lib/mapping/ekf.py
        - thesis_lib/mapping/features.py
        - thesis_lib/mapping/grid.py
        - thesis_lib/mapping/leerecce.py
        - thesis_lib/mapping/mapfile.py
        - thesis_lib/outputs.py
        - thesis_lib/precision.py
        - thesis_lib/trace.py
      outs:
        - data/derived/localised/${item}:
            cache: false

  # ---- chapter 7 -------------------------------------------------------------------------
  ch7_compare:
    cmd: thesis ch7 compare --runs data/raw/runs/mixed --env mixed --out data/derived/ch7 --steps-every ${ch7.steps_every} --rebuild-every ${ch7.rebuild_every} --model data/derived/sensor_model.json --jobs 2 --quiet
    deps:
      - data/raw/runs/mixed
      - data/raw/environments/mixed.json
      - data/derived/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch7.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch7.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch7.steps_every
      - ch7.rebuild_every
    outs:
      - data/derived/ch7:
          cache: false
  ch7_notebook:
    cmd: thesis notebook run 02_ch7_grid_mapping
    deps:
      - notebooks/02_ch7_grid_mapping.ipynb
      - data/derived/ch7
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/notebook.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch7.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch7.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/notebooks_run.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - reports/figures/ch7:
          cache: false
      - reports/notebooks/02_ch7_grid_mapping.ipynb:
          cache: false
      - reports/notebooks/02_ch7_grid_mapping.html:
          cache: false
      - reports/metrics/ch7.json:  # the full claims; `dvc metrics show` reads reports/headline
          cache: false

  # ---- chapter 9 -------------------------------------------------------------------------
  ch9_grid:
    cmd: thesis ch9 grid --runs data/derived/localised --out data/derived/ch9 --counts ${ch9.counts} --runs-per-room ${ch9.runs_per_room} --model data/derived/sensor_model.json --jobs 2 --quiet
    deps:
      - data/derived/localised
      - data/derived/sensor_model.json
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch9.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch9.counts
      - ch9.runs_per_room
    outs:
      - data/derived/ch9:
          cache: false
  # the column test under the other can model (9.6.3, issue 19): the same columns starts and
  # seeds with knife-edge cans, localised and mapped as the ch9 grid is; knife-edge cans are a
  # model-world choice (the physical world computes its cylinders), so this test runs in the
  # model world and maps with that world's fitted sensor model
  ch9_knife_runs:
    cmd: thesis simulate runs --env columns --steps ${runs.steps} --seed ${runs.seed} --world model --can-model knife-edge --out data/raw/runs-knife-edge --quiet && for f in data/raw/runs-knife-edge/columns/*.jsonl; do thesis localise "$f" --out data/derived/localised-knife-edge/columns/$(basename "$f") --quiet || exit 1; done
    deps:
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/localise.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - runs.steps
      - runs.seed
    outs:
      - data/raw/runs-knife-edge:
          cache: false
      - data/derived/localised-knife-edge:
          cache: false
  ch9_knife_grid:
    cmd: thesis ch9 grid --runs data/derived/localised-knife-edge --rooms columns --out data/derived/ch9-knife-edge --counts ${ch9.counts} --runs-per-room ${ch9.runs_per_room} --model data/derived/model-world/sensor_model.json --jobs 2 --quiet
    deps:
      - data/derived/localised-knife-edge
      - data/derived/model-world/sensor_model.json
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch9.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch9.counts
      - ch9.runs_per_room
    outs:
      - data/derived/ch9-knife-edge:
          cache: false
  # Lee and Recce's maximum circle-test baseline (9.5.3): the sensitivity table of issue 19
  ch9_baselines:
    cmd: thesis ch9 baselines --runs data/derived/localised --out data/derived/ch9_baselines.csv --runs-per-room ${ch9.runs_per_room} --quiet
    deps:
      - data/derived/localised
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch9.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch9.runs_per_room
    outs:
      - data/derived/ch9_baselines.csv:
          cache: false
  # beyond the thesis (9.7.1, issue 25): odometry, EKF, joint estimation and true poses,
  # each mapped by both methods at 60 scans
  ch9_localise:
    cmd: thesis ch9 localise --runs data/derived/localised --out data/derived/ch9_localise --counts 60 --runs-per-room ${ch9.runs_per_room} --model data/derived/sensor_model.json --quiet
    deps:
      - data/derived/localised
      - data/derived/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch9.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch9.runs_per_room
    outs:
      - data/derived/ch9_localise:
          cache: false
  # beyond the thesis (9.6.6): exploration strategies x step lengths, both mappers (dask)
  ch9_strategies:
    cmd: thesis strategies --world physical --rooms empty,walls,columns --strategies ${strategies.strategies} --steps ${strategies.steps} --runs ${strategies.runs} --scans ${strategies.scans} --mappers bayes,leerecce --model data/derived/sensor_model.json --out data/derived/ch9_strategies --workers 2 --quiet
    deps:
      - data/raw/environments/empty.json
      - data/raw/environments/walls.json
      - data/raw/environments/columns.json
      - data/derived/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/commands/strategies.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/strategies.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/strategies.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - strategies.strategies
      - strategies.steps
      - strategies.runs
      - strategies.scans
    outs:
      - data/derived/ch9_strategies:
          cache: false
  ch9_notebook:
    cmd: thesis notebook run 03_ch9_bayesian_mapping
    deps:
      - notebooks/03_ch9_bayesian_mapping.ipynb
      - data/derived/ch9
      - data/derived/ch9-knife-edge
      - data/derived/ch9_localise
      - data/derived/ch9_strategies
      - data/derived/localised
      - data/derived/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/notebook.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_examples.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/strategies.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch9.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/notebooks_run.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/strategies.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - reports/figures/ch9:
          cache: false
      - reports/notebooks/03_ch9_bayesian_mapping.ipynb:
          cache: false
      - reports/notebooks/03_ch9_bayesian_mapping.html:
          cache: false
      - reports/metrics/ch9.json:  # the full claims; `dvc metrics show` reads reports/headline
          cache: false

  # ---- the model world (issue 18): chapters 7 and 9 again, with echoes drawn from chapter 8's
  # own models (the thesis's published values) and mapped with the model fitted to that
  # world's calibration; `thesis worlds` sets every claim's verdict beside the physical one
  sensor_model_model_world:
    cmd: thesis fit-sensor data/raw/calibration --out data/derived/model-world/sensor_model.json --quiet
    deps:
      - data/raw/calibration
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/fit_sensor.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/real.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/fit.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - data/derived/model-world/sensor_model.json:
          cache: false
  runs_model_world:
    foreach: [empty, walls, columns]
    do:
      cmd: thesis simulate runs --env ${item} --steps ${runs.steps} --seed ${runs.seed} --world model --out data/raw/runs-model-world --quiet && for f in data/raw/runs-model-world/${item}/*.jsonl; do thesis localise "$f" --out data/derived/model-world/localised/${item}/$(basename "$f") --quiet || exit 1; done
      deps:
        - data/raw/environments/${item}.json
        - thesis_lib/__init__.py
        - thesis_lib/cli.py
        - thesis_lib/commands/__init__.py
        - thesis_lib/commands/_simulate_calibration.py
        - thesis_lib/commands/localise.py
        - thesis_lib/commands/simulate.py
        - thesis_lib/errors.py
        - thesis_lib/geometry.py
        - thesis_lib/jsonio.py
        - thesis_lib/mapping/__init__.py
        - thesis_lib/mapping/ekf.py
        - thesis_lib/mapping/features.py
        - thesis_lib/mapping/grid.py
        - thesis_lib/mapping/leerecce.py
        - thesis_lib/mapping/mapfile.py
        - thesis_lib/outputs.py
        - thesis_lib/paths.py
        - thesis_lib/precision.py
        - thesis_lib/robot/__init__.py
        - thesis_lib/robot/arne.py
        - thesis_lib/robot/explore.py
        - thesis_lib/robot/runs.py
        - thesis_lib/robot/units.py
        - thesis_lib/sonar/__init__.py
        - thesis_lib/sonar/calibration.py
        - thesis_lib/sonar/model.py
        - thesis_lib/sonar/physics.py
        - thesis_lib/sonar/simulate.py
        - thesis_lib/sonar/worlds.py
        - thesis_lib/trace.py
        - thesis_lib/world.py
      params:
        - runs.steps
        - runs.seed
      outs:
        - data/raw/runs-model-world/${item}:
            cache: false
        - data/derived/model-world/localised/${item}:
            cache: false
  runs_mixed_model_world:
    cmd: thesis simulate runs --env mixed --steps ${ch7.steps} --seed ${ch7.seed} --world model --out data/raw/runs-model-world --quiet
    deps:
      - data/raw/environments/mixed.json
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch7.steps
      - ch7.seed
    outs:
      - data/raw/runs-model-world/mixed:
          cache: false
  ch7_compare_model_world:
    cmd: thesis ch7 compare --runs data/raw/runs-model-world/mixed --env mixed --out data/derived/model-world/ch7 --steps-every ${ch7.steps_every} --rebuild-every ${ch7.rebuild_every} --model data/derived/model-world/sensor_model.json --jobs 2 --quiet
    deps:
      - data/raw/runs-model-world/mixed
      - data/raw/environments/mixed.json
      - data/derived/model-world/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch7.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch7.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch7.steps_every
      - ch7.rebuild_every
    outs:
      - data/derived/model-world/ch7:
          cache: false
  ch9_grid_model_world:
    cmd: thesis ch9 grid --runs data/derived/model-world/localised --out data/derived/model-world/ch9 --counts ${ch9.counts} --runs-per-room ${ch9.runs_per_room} --model data/derived/model-world/sensor_model.json --jobs 2 --quiet
    deps:
      - data/derived/model-world/localised
      - data/derived/model-world/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch9.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch9.counts
      - ch9.runs_per_room
    outs:
      - data/derived/model-world/ch9:
          cache: false
  ch9_localise_model_world:
    cmd: thesis ch9 localise --runs data/derived/model-world/localised --out data/derived/model-world/ch9_localise --counts 60 --runs-per-room ${ch9.runs_per_room} --model data/derived/model-world/sensor_model.json --quiet
    deps:
      - data/derived/model-world/localised
      - data/derived/model-world/sensor_model.json
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/ch9.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch9.runs_per_room
    outs:
      - data/derived/model-world/ch9_localise:
          cache: false
  worlds:
    cmd: thesis worlds --out data/derived/worlds --quiet
    deps:
      - data/derived/ch7
      - data/derived/ch9
      - data/derived/ch9_localise
      - data/derived/model-world/ch7
      - data/derived/model-world/ch9
      - data/derived/model-world/ch9_localise
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/worlds.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch7.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/experiments/worlds.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - data/derived/worlds:
          cache: false

  # ---- chapter 6 -------------------------------------------------------------------------
  ch6_watermaze:
    cmd: thesis watermaze --env watermaze --world physical --seed ${ch6.seed} --train-steps ${ch6.watermaze.train_steps} --max-steps ${ch6.watermaze.max_steps} --extra-starts ${ch6.watermaze.extra_starts} --out data/derived/ch6/watermaze --quiet
    deps:
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/commands/watermaze.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch6.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch6.py
      - thesis_lib/geometry.py
      - thesis_lib/hippocampus/__init__.py
      - thesis_lib/hippocampus/control.py
      - thesis_lib/hippocampus/frames.py
      - thesis_lib/hippocampus/modes.py
      - thesis_lib/hippocampus/place.py
      - thesis_lib/hippocampus/recall.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch6.seed
      - ch6.watermaze
    outs:
      - data/derived/ch6/watermaze:
          cache: false
  ch6_quality:
    cmd: thesis ch6 quality --world physical --runs ${ch6.quality.runs} --steps ${ch6.quality.steps} --out data/derived/ch6/quality --seed ${ch6.seed} --quiet
    deps:
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/ch6.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch6.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch6.py
      - thesis_lib/geometry.py
      - thesis_lib/hippocampus/__init__.py
      - thesis_lib/hippocampus/control.py
      - thesis_lib/hippocampus/frames.py
      - thesis_lib/hippocampus/modes.py
      - thesis_lib/hippocampus/place.py
      - thesis_lib/hippocampus/recall.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch6.seed
      - ch6.quality
    outs:
      - data/derived/ch6/quality:
          cache: false
  ch6_placeunits:
    cmd: thesis ch6 placeunits --world physical --out data/derived/ch6/placeunits --seed ${ch6.seed} --quiet
    deps:
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/ch6.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch6.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch6.py
      - thesis_lib/geometry.py
      - thesis_lib/hippocampus/__init__.py
      - thesis_lib/hippocampus/control.py
      - thesis_lib/hippocampus/frames.py
      - thesis_lib/hippocampus/modes.py
      - thesis_lib/hippocampus/place.py
      - thesis_lib/hippocampus/recall.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch6.seed
    outs:
      - data/derived/ch6/placeunits:
          cache: false
  ch6_consistency:
    cmd: thesis ch6 consistency --world physical --out data/derived/ch6/consistency --seed ${ch6.seed} --repeats ${ch6.consistency.repeats} --quiet
    deps:
      - data/raw/environments
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/_simulate_calibration.py
      - thesis_lib/commands/ch6.py
      - thesis_lib/commands/simulate.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch6.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch6.py
      - thesis_lib/geometry.py
      - thesis_lib/hippocampus/__init__.py
      - thesis_lib/hippocampus/control.py
      - thesis_lib/hippocampus/frames.py
      - thesis_lib/hippocampus/modes.py
      - thesis_lib/hippocampus/place.py
      - thesis_lib/hippocampus/recall.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    params:
      - ch6.seed
      - ch6.consistency
    outs:
      - data/derived/ch6/consistency:
          cache: false
  ch6_notebook:
    cmd: thesis notebook run 04_ch6_hippocampus
    deps:
      - notebooks/04_ch6_hippocampus.ipynb
      - data/derived/ch6/watermaze
      - data/derived/ch6/quality
      - data/derived/ch6/placeunits
      - data/derived/ch6/consistency
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/notebook.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch6.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/ch6.py
      - thesis_lib/geometry.py
      - thesis_lib/hippocampus/__init__.py
      - thesis_lib/hippocampus/control.py
      - thesis_lib/hippocampus/frames.py
      - thesis_lib/hippocampus/modes.py
      - thesis_lib/hippocampus/place.py
      - thesis_lib/hippocampus/recall.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/notebooks_run.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/calibration.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/physics.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/sonar/worlds.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - reports/figures/ch6:
          cache: false
      - reports/notebooks/04_ch6_hippocampus.ipynb:
          cache: false
      - reports/notebooks/04_ch6_hippocampus.html:
          cache: false
      - reports/metrics/ch6.json:  # the full claims; `dvc metrics show` reads reports/headline
          cache: false

  # ---- real data -------------------------------------------------------------------------
  import_real:
    cmd: thesis import imperial-nxt data/external/imperial-nxt --out data/raw/real/imperial-nxt
    deps:
      - data/external/imperial-nxt
      - thesis_lib/__init__.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/import_data.py
      - thesis_lib/errors.py
      - thesis_lib/geometry.py
      - thesis_lib/importers/__init__.py
      - thesis_lib/importers/imperial_nxt.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      # persist: DVC must not delete the committed import before the command runs; the
      # importer checks its whole source first and replaces the files atomically
      - data/raw/real/imperial-nxt:
          cache: false
          persist: true
  # learn the NXT sensor from the recording (9.7.2), score it on held-out scans, map with
  # every method (issue 20, experiments/real.py)
  real:
    cmd: thesis real run --trace data/raw/real/imperial-nxt/scans-360.jsonl --env data/raw/real/imperial-nxt/imperial-nxt.json --out data/derived/real/imperial-nxt --quiet
    deps:
      - data/raw/real/imperial-nxt
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/real.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/real.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/fit.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - data/derived/real/imperial-nxt:
          cache: false
  real_notebook:
    cmd: thesis notebook run 05_real_data
    deps:
      - notebooks/05_real_data.ipynb
      - data/raw/real/imperial-nxt
      - data/derived/real/imperial-nxt
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/notebook.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_checks.py
      - thesis_lib/experiments/real.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/figures/__init__.py
      - thesis_lib/figures/real.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/notebooks_run.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/plotting.py
      - thesis_lib/precision.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/fit.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - reports/figures/real:
          cache: false
      - reports/notebooks/05_real_data.ipynb:
          cache: false
      - reports/notebooks/05_real_data.html:
          cache: false
      - reports/metrics/real.json:  # the full claims; `dvc metrics show` reads reports/headline
          cache: false

  # ---- the scorecard ---------------------------------------------------------------------
  report:
    cmd: thesis report
    deps:
      - reports/metrics
      - reports/figures
      - reports/notebooks
      - data/derived/ch9/quality.csv
      - data/derived/ch9/decimation.csv
      - data/derived/ch7/quality.csv
      - data/derived/ch6/quality/quality_stats.csv
      - data/derived/ch6/quality/quality.json
      - data/derived/sensor_model.json
      - data/derived/worlds
      - thesis_lib/__init__.py
      - thesis_lib/claims.py
      - thesis_lib/cli.py
      - thesis_lib/commands/__init__.py
      - thesis_lib/commands/report.py
      - thesis_lib/errors.py
      - thesis_lib/experiments/__init__.py
      - thesis_lib/experiments/ch7.py
      - thesis_lib/experiments/ch9.py
      - thesis_lib/experiments/ch9_localise.py
      - thesis_lib/experiments/runs.py
      - thesis_lib/experiments/stats.py
      - thesis_lib/experiments/tables.py
      - thesis_lib/experiments/worlds.py
      - thesis_lib/geometry.py
      - thesis_lib/jsonio.py
      - thesis_lib/mapping/__init__.py
      - thesis_lib/mapping/bayes/__init__.py
      - thesis_lib/mapping/bayes/bounds.py
      - thesis_lib/mapping/bayes/combine.py
      - thesis_lib/mapping/bayes/compiled.py
      - thesis_lib/mapping/bayes/echoes.py
      - thesis_lib/mapping/bayes/edges.py
      - thesis_lib/mapping/bayes/freespace.py
      - thesis_lib/mapping/bayes/localise.py
      - thesis_lib/mapping/bayes/map_kernels.py
      - thesis_lib/mapping/bayes/mapper.py
      - thesis_lib/mapping/bayes/meanfield.py
      - thesis_lib/mapping/bayes/params.py
      - thesis_lib/mapping/bayes/plausible.py
      - thesis_lib/mapping/bayes/readings.py
      - thesis_lib/mapping/bayes/score.py
      - thesis_lib/mapping/bayes/search.py
      - thesis_lib/mapping/bayes/search_kernels.py
      - thesis_lib/mapping/bayes/walls.py
      - thesis_lib/mapping/certainty.py
      - thesis_lib/mapping/ekf.py
      - thesis_lib/mapping/features.py
      - thesis_lib/mapping/grid.py
      - thesis_lib/mapping/leerecce.py
      - thesis_lib/mapping/mapfile.py
      - thesis_lib/mapping/neural.py
      - thesis_lib/mapping/planning.py
      - thesis_lib/mapping/quality.py
      - thesis_lib/mapping/registry.py
      - thesis_lib/mapping/warmup.py
      - thesis_lib/outputs.py
      - thesis_lib/paths.py
      - thesis_lib/precision.py
      - thesis_lib/report.py
      - thesis_lib/robot/__init__.py
      - thesis_lib/robot/arne.py
      - thesis_lib/robot/explore.py
      - thesis_lib/robot/runs.py
      - thesis_lib/robot/units.py
      - thesis_lib/sonar/__init__.py
      - thesis_lib/sonar/model.py
      - thesis_lib/sonar/simulate.py
      - thesis_lib/trace.py
      - thesis_lib/world.py
    outs:
      - reports/README.md:
          cache: false
      - reports/index.html:
          cache: false
      # what `dvc plots show` and `dvc metrics show` read (thesis_lib/report.py)
      - reports/curves:
          cache: false
      - reports/headline:
          cache: false

# `dvc plots show` / `dvc plots diff`: the chapters' curves, means over runs
# (reports/curves/*.csv, written by the report stage from data/derived/)
plots:
  - fig9_13_quality_vs_scans:
      template: linear
      x: scans
      y:
        reports/curves/ch9_quality_vs_scans.csv: [empty_bayes, empty_leerecce, walls_bayes,
          walls_leerecce, columns_bayes, columns_leerecce]
      title: "Figure 9.13: map quality against scans (mean over runs)"
      x_label: scans
      y_label: map quality (Lee and Recce)
  - fig9_14_decimation:
      template: linear
      x: viewpoints
      y:
        reports/curves/ch9_decimation.csv: [bayes_n1, bayes_n2, bayes_n8, leerecce_n1,
          leerecce_n2]
      title: "Figure 9.14: quality against viewpoints, 1 scan in n kept"
      x_label: viewpoint number
      y_label: map quality (Lee and Recce)
  - ch7_coverage_vs_steps:
      template: linear
      x: steps
      y:
        reports/curves/ch7_coverage_vs_steps.csv: [neural, limcho, elfes, leerecce]
      title: "Chapter 7: true wall length marked occupied against steps"
      x_label: steps
      y_label: wall coverage (fraction)
  - ch7_quality_vs_steps:
      template: linear
      x: steps
      y:
        reports/curves/ch7_quality_vs_steps.csv: [neural, limcho, elfes, leerecce]
      title: "Chapter 7: map quality against steps"
      x_label: steps
      y_label: map quality (Lee and Recce)
  - fig6_6_quality_difference:
      template: linear
      x: step
      y:
        reports/curves/ch6_quality_difference.csv: [mean_difference]
      title: "Figure 6.6: map quality with minus without the hippocampus"
      x_label: step
      y_label: quality difference

# `dvc metrics show`: a few headline numbers per chapter (the full claims: reports/metrics)
metrics:
  - reports/headline/ch8.json
  - reports/headline/ch7.json
  - reports/headline/ch9.json
  - reports/headline/ch6.json
  - reports/headline/real.json
