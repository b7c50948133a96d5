# The paper's in-class plate (Feng et al. 2019, Sec. V): honeydew, strawberry and broccoli,
# two or three pieces each, on a lettuce base (every piece on lettuce: placement stack;
# the beds are part of the plate, not food to acquire). Used by bench/plates.py.
plate:
  center: [0.45, 0.0]
  radius: 0.11
seed: 41
items:
  - {food: honeydew, xy: [0.0600, 0.0000], yaw_deg: 0, placement: stack}
  - {food: strawberry, xy: [0.0300, 0.0520], yaw_deg: 60, placement: stack}
  - {food: broccoli, xy: [-0.0300, 0.0520], yaw_deg: 120, placement: stack}
  - {food: honeydew, xy: [-0.0600, 0.0000], yaw_deg: 0, placement: stack}
  - {food: strawberry, xy: [-0.0300, -0.0520], yaw_deg: 60, placement: stack}
  - {food: broccoli, xy: [0.0300, -0.0520], yaw_deg: 120, placement: stack}
  - {food: strawberry, xy: [0.0, 0.0], yaw_deg: 0, placement: stack}
