# The default simulated greenhouse (gh-bt sim render --world worlds/default.yaml).
# Every field is described in docs/simulator.md; units are in the names (m), fractions are 0..1.
layout:
  rails: 4               # rail pairs (working paths)
  rail_pitch_m: 1.60     # centreline to centreline of neighbouring pairs
  rail_length_m: 30.0
  next_rail: left        # rail 1 lies to the left (+y) of rail 0
rails:
  gauge_m: 0.55
  pipe_diameter_m: 0.051
  pipe_height_m: 0.10    # pipe centre above the floor
aisle:
  edge_x_m: 0.0          # ground boundary: concrete for x < edge_x_m
end_wall:
  gap_m: 0.30            # rail end to wall
  height_m: 3.0
canopy:
  offset_m: 0.42         # rail centreline to canopy face
  face_jitter_m: 0.03
  height_m: 2.0
  plant_spacing_m: 0.50
  gap_fraction: 0.08
  hole_fraction: 0.20
  leaf_reach_m: 0.14
  leaf_density: 0.12
leaves:
  floor_density: 0.04
  rail_density: 0.05
seed: 1
