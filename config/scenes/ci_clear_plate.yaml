# The clear-plate end-to-end test's plate (tests/test_clear_plate_e2e.py): seven foods of different
# kinds and visual groups that the paper's robot skewered well with at least one action
# (config/food_success_rates.yaml), one against the rim, a banana on lettuce at the rim,
# and a cantaloupe, which the test's detector calls "kiwi" (its class names swapped): the
# arm must skewer it without knowing what it is. Positions are relative to the plate
# centre (m); the plate centre is in the robot base frame on the table top.
plate:
  center: [0.45, 0.0]
  radius: 0.11
seed: 2
items:
  - {food: carrot, xy: [-0.03, -0.02], yaw_deg: 20, placement: isolated}
  - {food: grape, xy: [0.045, 0.03], yaw_deg: 0, placement: isolated}
  - {food: strawberry, xy: [0.0, 0.093], yaw_deg: 0, placement: wall}
  - {food: apple, xy: [-0.05, 0.045], yaw_deg: 45, placement: isolated}
  - {food: broccoli, xy: [0.05, -0.035], yaw_deg: 120, placement: isolated}
  - {food: cantaloupe, xy: [0.0, -0.07], yaw_deg: 0, placement: isolated}
  - {food: banana, xy: [-0.083, -0.03], yaw_deg: 0, placement: stack}
