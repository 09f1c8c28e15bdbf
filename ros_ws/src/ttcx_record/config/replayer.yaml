replayer:
  ros__parameters:
    bag: ""                    # bag folder to play
    rate: 1.0                  # bag seconds per wall second
    start_offset_s: 0.0        # start this far into the bag [s]
    loop: false
    topics: ["*"]              # "*" = every topic in the bag
    exclude_topics: [""]       # e.g. ["/ttcx/fused_state", "/ttcx/forecast"] to re-run a predictor
    clock: auto                # auto | bag_time | none
    clock_hz: 100.0            # clock=bag_time: /clock messages per wall second
    wait_for_subscribers: [""] # topics that need a subscriber before playback starts
    wait_timeout_s: 30.0
    linger_s: 1.0              # keep publishers alive after the last message [s]
    exit_when_done: true
