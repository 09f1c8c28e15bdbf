# Parameters of every controller node (the launcher names them controller_<camera id> and sets
# camera_id per camera). Types follow the defaults: write 1.0 for a float.
/**:
  ros__parameters:
    policy: picol            # picol | lookahead | static | round_robin | uniform | greedy
    task: network            # picol/greedy loss: network | route | link
    gamma: 1.0               # picol learning rate (paper: 1)
    epsilon: 0.0             # picol exploration (paper: 0 network, 0.3 route and link)
    warmup_steps: 60         # uniformly random steps first (paper: the first hour)
    forget: 0.0              # picol: discount of old log-weights (0.0 = the paper's PiCOL)
    bonus: 0.0               # lookahead: weight of a link's staleness (0.0 = expected capture)
    origin: ""               # task=route: trip origin node
    destination: ""          # task=route: trip destination node
    static_orientation: 0    # orientation index held by 'static'
    dwell_steps: 5           # round_robin: control steps per orientation
    seed: 0                  # run seed; each camera derives its own stream from it
    trigger: fused_state     # fused_state: decide t+1 on the fused state of t | timer
    step_s: 0.0              # trigger=timer: control period [s]; 0.0 = the network's step_s
    peer_timeout_s: 2.0      # wall seconds to wait for the other cameras' actions of a step
    policy_file: ""          # policy saved every step, resumed after a restart ("" = off)
