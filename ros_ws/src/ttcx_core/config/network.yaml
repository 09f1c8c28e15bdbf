network:
  ros__parameters:
    scenario: flatbush   # shipped scenario name, or a path to a network YAML file
