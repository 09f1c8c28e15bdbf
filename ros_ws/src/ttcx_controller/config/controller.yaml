# Parameters of every controller node (the launcher names them controller_<camera id> and sets
# camera_id per camera). Types follow the defaults: write 1.0 for a float.
/**:
  ros__parameters:
    policy: round_robin      # static | round_robin | uniform  (picol: issue 5)
    static_orientation: 0    # orientation index held by 'static'
    dwell_steps: 5           # round_robin: control steps per orientation
    seed: 0                  # run seed; each camera derives its own stream from it
    trigger: fused_state     # fused_state: decide t+1 on the fused state of t | timer
    step_s: 0.0              # trigger=timer: control period [s]; 0.0 = the network's step_s
