"""TTC-X simulator bridge: scenarios (network data), the network server, and (issue 3) SUMO."""
