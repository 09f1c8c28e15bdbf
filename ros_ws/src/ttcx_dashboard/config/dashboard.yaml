dashboard:
  ros__parameters:
    host: 127.0.0.1          # address to listen on (localhost unless told otherwise)
    port: 8765               # TCP port; 0 = any free port; a taken port falls back to a free one
    token_file: ""           # file holding the operator's token; "" = read-only (no actions)
    push_period_s: 0.2       # shortest time between two pushes of the state to a page [s]
    stale_after_s: 10.0      # no message for this long: the page says so [s]
    service_timeout_s: 5.0   # operator action: wait this long for the service [s]
    wait_log_period_s: 5.0   # while no network arrived: log that it waits this often [s]
    foxglove_port: -1        # Foxglove WebSocket server (read-only, on host); -1 = off, 0 = any free port
