# A cluttered plate for the demo and the tests: one item of each visual group, in each
# placement. Positions are relative to the plate centre (m); the plate centre is in the
# robot base frame on the table top (z = 0). placement: isolated | wall | stack.
plate:
  center: [0.45, 0.0]
  radius: 0.11
seed: 1
items:
  - {food: carrot, xy: [-0.03, -0.02], yaw_deg: 20, placement: isolated}
  - {food: cantaloupe, xy: [0.045, 0.03], yaw_deg: 70, placement: isolated}
  - {food: strawberry, xy: [0.0, 0.093], yaw_deg: 0, placement: wall}
  - {food: banana, xy: [-0.055, 0.045], yaw_deg: 0, placement: stack}
  - {food: broccoli, xy: [0.05, -0.035], yaw_deg: 120, placement: isolated}
  - {food: grape, xy: [-0.02, -0.092], yaw_deg: 0, placement: wall}
