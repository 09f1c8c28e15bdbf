route_planner:
  ros__parameters:
    trip_origin: ""           # trip mode: origin node ("" = off: the plan_route service only)
    trip_destination: ""      # trip mode: destination node
    trip_start_min: 290.0     # trip mode: minute of day the vehicle leaves the origin
