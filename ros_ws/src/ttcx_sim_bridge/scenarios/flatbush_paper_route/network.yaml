# The Flatbush twin with the paper's route case (issue 16): node 3 moved nearer the corridor
# (150, 300) and its links 4-3 and 3-1 given 3 lanes and a 40 mph (17.88 m/s) limit, so that the
# fastest 12 -> 8 trip goes 12-6-4-3-1-8, as in the paper, and 12-6-4-2-1-8 once 3-1 is seen
# closed. Topology, ids and cameras are flatbush's (the same model fingerprint). Schematic and
# NOT calibrated, like flatbush (see that folder's README.md); only the route experiment uses it.
name: flatbush_paper_route
step_s: 60.0            # control step [s]: one simulated minute
speed_limit: 11.176     # default posted limit [m/s] = 25 mph (NYC default)
nodes:                  # id: {kind, x [m], y [m]}
  "1":  {kind: intersection, x: 0.0, y: 0.0}
  "2":  {kind: intersection, x: 0.0, y: 250.0}
  "3":  {kind: intersection, x: 150.0, y: 300.0}
  "4":  {kind: intersection, x: 0.0, y: 480.0}
  "5":  {kind: intersection, x: 250.0, y: 700.0}
  "6":  {kind: intersection, x: 0.0, y: 700.0}
  "8":  {kind: boundary, x: 0.0, y: -200.0}
  "9":  {kind: boundary, x: -200.0, y: 330.0}
  "10": {kind: boundary, x: -220.0, y: 180.0}
  "11": {kind: boundary, x: 450.0, y: 700.0}
  "12": {kind: boundary, x: 0.0, y: 900.0}
  "70": {kind: boundary, x: -250.0, y: 15.0}
  "71": {kind: boundary, x: -250.0, y: -15.0}
links:                  # id "from-to": {lanes, [length_m], [speed_limit]}; length defaults to the
  "1-2":  {lanes: 3}    #   straight-line distance between the two nodes
  "1-70": {lanes: 2}
  "1-8":  {lanes: 3}
  "2-1":  {lanes: 3}
  "2-4":  {lanes: 3}
  "2-10": {lanes: 1}
  "3-1":  {lanes: 3, speed_limit: 17.88}
  "4-2":  {lanes: 3}
  "4-3":  {lanes: 3, speed_limit: 17.88}
  "4-6":  {lanes: 3}
  "5-3":  {lanes: 2}
  "5-6":  {lanes: 2}
  "6-4":  {lanes: 3}
  "6-12": {lanes: 3}
  "71-1": {lanes: 2}
  "9-2":  {lanes: 1}
  "10-2": {lanes: 1}
  "11-5": {lanes: 2}
  "12-6": {lanes: 3}
cameras:                # one PTC per camera intersection; an orientation faces one neighbouring
  "1":                  #   road and covers its links in both directions
    node: "1"
    slew_time_s: 3.0
    min_dwell_s: 0.0
    orientations:
      - {name: "north to node 2", links: ["1-2", "2-1"]}
      - {name: "west to nodes 70/71", links: ["1-70", "71-1"]}
      - {name: "south to node 8", links: ["1-8"]}
      - {name: "east to node 3", links: ["3-1"]}
  "2":
    node: "2"
    slew_time_s: 3.0
    min_dwell_s: 0.0
    orientations:
      - {name: "south to node 1", links: ["1-2", "2-1"]}
      - {name: "north to node 4", links: ["2-4", "4-2"]}
      - {name: "west to node 10", links: ["2-10", "10-2"]}
      - {name: "north-west to node 9", links: ["9-2"]}
  "3":
    node: "3"
    slew_time_s: 3.0
    min_dwell_s: 0.0
    orientations:
      - {name: "south-west to node 1", links: ["3-1"]}
      - {name: "north-west to node 4", links: ["4-3"]}
      - {name: "north to node 5", links: ["5-3"]}
  "4":
    node: "4"
    slew_time_s: 3.0
    min_dwell_s: 0.0
    orientations:
      - {name: "south to node 2", links: ["2-4", "4-2"]}
      - {name: "south-east to node 3", links: ["4-3"]}
      - {name: "north to node 6", links: ["4-6", "6-4"]}
  "5":
    node: "5"
    slew_time_s: 3.0
    min_dwell_s: 0.0
    orientations:
      - {name: "south to node 3", links: ["5-3"]}
      - {name: "west to node 6", links: ["5-6"]}
      - {name: "east to node 11", links: ["11-5"]}
  "6":
    node: "6"
    slew_time_s: 3.0
    min_dwell_s: 0.0
    orientations:
      - {name: "south to node 4", links: ["4-6", "6-4"]}
      - {name: "east to node 5", links: ["5-6"]}
      - {name: "north to node 12", links: ["6-12", "12-6"]}
