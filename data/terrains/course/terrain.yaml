# hexpipe course: every parameter that made the files beside this one.
# Rebuild: hexpipe build-terrain course --sequence low-grass,rocky,tall-grass --segment-m 3 --seed 0
# Segment k spans [begin_m, end_m) along x (world metres, spawn at x = 0); the ground-truth label switches at each boundary.
terrain: course
seed: 0
generator: hexpipe 0.1.0 (hexpipe.terrain.course)
course:
  sequence: [low-grass, rocky, tall-grass]
  segment_m: 3.0
  transition_m: 0.5
  seed: 0
  width_m: 4.0
  back_m: 1.5
  tail_m: 1.0
  difficulty: 1.0
segments:
- index: 0
  label: low-grass
  begin_m: -1.5
  end_m: 3.0
  drag_pa_s: 0.3
  seed: 3619698374
  geom: terrain_0
  heightfield: heightfield_0.bin
  params:
    name: low-grass
    seed: 3619698374
    size_m: [4.5, 4.0]
    origin_from_back_m: 1.5
    difficulty: 1.0
    cell_m: 0.05
    pad_radius_m: 0.45
    pad_blend_m: 0.3
    base_depth_m: 0.1
    layers:
    - {std_m: 0.015, corr_length_m: 0.6}
    - {std_m: 0.004, corr_length_m: 0.12}
    stones: {density_per_m2: 0.0, radius_min_m: 0.04, radius_max_m: 0.12, height_min_m: 0.02, height_max_m: 0.06}
    ground:
      friction: 0.9
      torsional_friction: 0.02
      rolling_friction: 0.001
      solref_timeconst_s: 0.03
      solref_dampratio: 1.0
      solimp: [0.9, 0.97, 0.01]
    drag_pa_s: 0.3
    stalks: {density_per_m2: 30.0, height_min_m: 0.05, height_max_m: 0.12, blade_width_m: 0.012}
- index: 1
  label: rocky
  begin_m: 3.0
  end_m: 6.0
  drag_pa_s: 0.0
  seed: 1349218077
  geom: terrain_1
  heightfield: heightfield_1.bin
  params:
    name: rocky
    seed: 1349218077
    size_m: [3.0, 4.0]
    origin_from_back_m: 1.5
    difficulty: 1.0
    cell_m: 0.025
    pad_radius_m: 0.45
    pad_blend_m: 0.3
    base_depth_m: 0.1
    layers:
    - {std_m: 0.04, corr_length_m: 0.7}
    - {std_m: 0.008, corr_length_m: 0.12}
    - {std_m: 0.002, corr_length_m: 0.02}
    stones: {density_per_m2: 3.0, radius_min_m: 0.04, radius_max_m: 0.12, height_min_m: 0.02, height_max_m: 0.06}
    ground:
      friction: 0.8
      torsional_friction: 0.02
      rolling_friction: 0.001
      solref_timeconst_s: 0.01
      solref_dampratio: 1.0
      solimp: [0.95, 0.99, 0.001]
    drag_pa_s: 0.0
    stalks: {density_per_m2: 0.0, height_min_m: 0.3, height_max_m: 0.45, blade_width_m: 0.02}
- index: 2
  label: tall-grass
  begin_m: 6.0
  end_m: 10.0
  drag_pa_s: 3.0
  seed: 286917177
  geom: terrain_2
  heightfield: heightfield_2.bin
  params:
    name: tall-grass
    seed: 286917177
    size_m: [4.0, 4.0]
    origin_from_back_m: 1.5
    difficulty: 1.0
    cell_m: 0.05
    pad_radius_m: 0.45
    pad_blend_m: 0.3
    base_depth_m: 0.1
    layers:
    - {std_m: 0.01, corr_length_m: 0.6}
    - {std_m: 0.003, corr_length_m: 0.12}
    stones: {density_per_m2: 0.0, radius_min_m: 0.04, radius_max_m: 0.12, height_min_m: 0.02, height_max_m: 0.06}
    ground:
      friction: 0.8
      torsional_friction: 0.02
      rolling_friction: 0.001
      solref_timeconst_s: 0.03
      solref_dampratio: 1.0
      solimp: [0.9, 0.97, 0.01]
    drag_pa_s: 3.0
    stalks: {density_per_m2: 40.0, height_min_m: 0.3, height_max_m: 0.5, blade_width_m: 0.02}
boundaries_m: [3.0, 6.0]
transition_m: 0.5
derived:
  heightfield:
    file: heightfield.png
    nrow: 161
    ncol: 461
    dx_m: 0.025
    dy_m: 0.025
    x0_m: -1.5
    y0_m: -2.0
    geom_pos_m: [4.25, 0.0, -0.10321324569786353]
    z_range_m: 0.22495194454845557
    pad_level: 117
    level_step_m: 0.000882164488425316
    note: 'the whole course (for viewing and height lookups); MuJoCo loads one heightfield_<k>.bin per
      segment (pieces: float32 heights, exact)'
  pieces:
  - geom: terrain_0
    file: heightfield_0.bin
    ncol: 91
    nrow: 81
    cell_m: 0.05
    x_from_m: -1.5
    x_to_m: 3.0
    size: [2.25, 2.0, 0.0779651328921318, 0.1]
    pos_z_m: -0.042965393513441086
  - geom: terrain_1
    file: heightfield_1.bin
    ncol: 121
    nrow: 161
    cell_m: 0.025
    x_from_m: 3.0
    x_to_m: 6.0
    size: [1.5, 2.0, 0.22495194524526596, 0.1]
    pos_z_m: -0.10315841436386108
  - geom: terrain_2
    file: heightfield_2.bin
    ncol: 81
    nrow: 81
    cell_m: 0.05
    x_from_m: 6.0
    x_to_m: 10.0
    size: [2.0, 2.0, 0.08280444517731667, 0.1]
    pos_z_m: -0.0594857819378376
  z_min_m: -0.10315841436386103
  z_max_m: 0.12179353088140482
  max_rise_15cm_m: 0.07045443570140325
  forward_extent_m: 10.0
  spawn_pad:
    center_m: [0.0, 0.0, 0.0]
    radius_m: 0.45
  terrain_geom: [terrain_0, terrain_1, terrain_2]
  drag_profile:
    x_m: [-1.5, 2.75, 3.25, 5.75, 6.25, 10.0]
    drag_pa_s: [0.3, 0.3, 0.0, 0.0, 3.0, 3.0]
files:
  scene: scene.xml
  robot: robot.xml
  heightfield: heightfield.png
  segments: [heightfield_0.bin, heightfield_1.bin, heightfield_2.bin]
  stalks: stalks.stl
  preview: preview.png
  render: render.png
preview: course-map
units:
  segments[].params.name: '-'
  segments[].params.seed: '-'
  segments[].params.size_m: m
  segments[].params.origin_from_back_m: m
  segments[].params.difficulty: '-'
  segments[].params.cell_m: m
  segments[].params.pad_radius_m: m
  segments[].params.pad_blend_m: m
  segments[].params.base_depth_m: m
  segments[].params.layers[].std_m: m
  segments[].params.layers[].corr_length_m: m
  segments[].params.stones.density_per_m2: 1/m^2
  segments[].params.stones.radius_min_m: m
  segments[].params.stones.radius_max_m: m
  segments[].params.stones.height_min_m: m
  segments[].params.stones.height_max_m: m
  segments[].params.ground.friction: '-'
  segments[].params.ground.torsional_friction: m
  segments[].params.ground.rolling_friction: m
  segments[].params.ground.solref_timeconst_s: s
  segments[].params.ground.solref_dampratio: '-'
  segments[].params.ground.solimp: -, -, m
  segments[].params.drag_pa_s: Pa*s
  segments[].params.stalks.density_per_m2: 1/m^2
  segments[].params.stalks.height_min_m: m
  segments[].params.stalks.height_max_m: m
  segments[].params.stalks.blade_width_m: m
