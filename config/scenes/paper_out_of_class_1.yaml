# The paper's out-of-class plate 1 (Feng et al. 2019, Sec. V): carrot, celery and bell pepper
# (the foods held out of the out-of-class SPANet) plus cantaloupe, two pieces each, on a
# lettuce base (placement stack). Used by bench/plates.py.
plate:
  center: [0.45, 0.0]
  radius: 0.11
seed: 42
items:
  - {food: carrot, xy: [0.0600, 0.0000], yaw_deg: 0, placement: stack}
  - {food: cantaloupe, xy: [0.0424, 0.0424], yaw_deg: 45, placement: stack}
  - {food: celery, xy: [0.0000, 0.0600], yaw_deg: 90, placement: stack}
  - {food: bell_pepper, xy: [-0.0424, 0.0424], yaw_deg: 135, placement: stack}
  - {food: carrot, xy: [-0.0600, 0.0000], yaw_deg: 0, placement: stack}
  - {food: cantaloupe, xy: [-0.0424, -0.0424], yaw_deg: 45, placement: stack}
  - {food: celery, xy: [-0.0000, -0.0600], yaw_deg: 90, placement: stack}
  - {food: bell_pepper, xy: [0.0424, -0.0424], yaw_deg: 135, placement: stack}
