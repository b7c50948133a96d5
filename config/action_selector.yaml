# Parameters of feeding-action-selector (ROS 2 parameter file: node name, then ros__parameters).
# Subscribes /feeding/food_items/scored, /joint_states, /feeding/acquisition/trials; serves
# /feeding/select_target (feeding_msgs/srv/SelectTarget); publishes /feeding/acquisition/target.
action_selector:
  ros__parameters:
    # greedy (the paper: the highest predicted success), epsilon_greedy, linucb (a
    # contextual bandit on SPANet's rates that learns from each attempt's outcome), or
    # thompson (for exploration sessions a fine-tune will learn from: top-two Thompson
    # sampling, each rate drawn from Beta(k p, k (1 - p)), k thompson_trials; with chance
    # 1 - thompson_leader the item's runner-up action is played instead of its leader).
    policy: greedy
    epsilon: 0.1
    thompson_trials: 10.0
    thompson_leader: 0.5
    # LinUCB figures of the lab's later work (alpha 0.01, L2 regularisation 1000). With
    # these the prior toward SPANet's rates is strong: a food that keeps failing with one
    # action moves to the runner-up after about lambda * (p1/p2 - 1) / |x|^2 failures
    # (acquisition/src/selector.rs); lambda 10 shifts after one or two.
    linucb_alpha: 0.01
    linucb_lambda: 1000.0
    seed: 1
    # What the policy learnt (LinUCB's arms, the exploration generator), kept across
    # restarts: one file per user, e.g. state/linucb_<user>.json; written after every trial,
    # read at start. A file that is corrupt or does not fit linucb_lambda or the context is
    # refused and the selector does not start, unless state_reset is true (then it starts
    # fresh and overwrites the file). Empty: nothing is kept.
    state_file: ""
    state_reset: false
    # Foods the person leaves on the plate, by label (the paper's plates: "all food items
    # on the plate except the lettuce"). What to eat may go by label; how to acquire never does.
    leave_labels: [lettuce]
    # Items whose rates are older than this are never chosen (s).
    max_age_s: 1.0
    urdf_path: urdf/jaco_forque.urdf
    base_frame: j2n6s200_link_base
    camera_frame: camera_color_optical_frame
    joint_history: 200
    joint_tolerance_s: 0.1
    use_sim_time: false
