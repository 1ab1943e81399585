# Parameters of the pipeline, grouped per stage. The thesis's values are the defaults in the
# library's parameter dataclasses (each with its section); what is here sets the experiments'
# sizes and seeds.
calibration:
  seed: 8            # the simulated calibration session of section 8.2
  small_radius: 0.015  # m: the physical world's second transducer (the thesis's is 19.2 mm)
runs:                # the chapter 9 data sets (9.4.3): one run from every start pose
  rooms: empty walls columns
  steps: 100         # scans per run: map quality levels off by then (9.5.2, figure 9.13)
  seed: 0            # run K of a room uses seed + K
ch7:
  steps: 60          # scans per run in the figure 7.4 room
  seed: 0
  steps_every: 1
  rebuild_every: 5   # the chapter 9 mapper is rebuilt every 5 scans (others are incremental)
ch9:
  counts: all        # figure 9.13's scan counts: every one, 1-100 ('default' is a 21-count subset)
  runs_per_room: 10
strategies:          # beyond the thesis (9.6.6): the exploration-strategy sweep (thesis strategies)
  strategies: wall,random,frontier,hybrid
  steps: 0.3,0.6,0.9   # m
  runs: 4            # start poses 0-3 of each room: 12 paired (room, run) per configuration
  scans: 100
ch6:
  seed: 1
  watermaze: {train_steps: 120, max_steps: 60, extra_starts: 24}
  quality: {runs: 10, steps: 60}
  consistency: {repeats: 4}   # two perfect-pose runs per seed, seeds 1-4 (issue 17)
