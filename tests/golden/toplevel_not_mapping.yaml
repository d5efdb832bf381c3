# The file holds a list, not a scenario mapping.
- scenario: {name: toplevel_not_mapping}   # E:1 wrong-type
- agents: []
