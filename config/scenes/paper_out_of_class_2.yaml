# The paper's out-of-class plate 2 (Feng et al. 2019, Sec. V): carrot, celery and bell pepper
# (the foods held out of the out-of-class SPANet) plus cantaloupe, two pieces each, on a
# lettuce base (placement stack). Used by bench/plates.py.
plate:
  center: [0.45, 0.0]
  radius: 0.11
seed: 43
items:
  - {food: carrot, xy: [0.0553, 0.0234], yaw_deg: 23, placement: stack}
  - {food: cantaloupe, xy: [0.0226, 0.0556], yaw_deg: 68, placement: stack}
  - {food: celery, xy: [-0.0234, 0.0553], yaw_deg: 113, placement: stack}
  - {food: bell_pepper, xy: [-0.0556, 0.0226], yaw_deg: 158, placement: stack}
  - {food: carrot, xy: [-0.0553, -0.0234], yaw_deg: 23, placement: stack}
  - {food: cantaloupe, xy: [-0.0226, -0.0556], yaw_deg: 68, placement: stack}
  - {food: celery, xy: [0.0234, -0.0553], yaw_deg: 113, placement: stack}
  - {food: bell_pepper, xy: [0.0556, -0.0226], yaw_deg: 158, placement: stack}
