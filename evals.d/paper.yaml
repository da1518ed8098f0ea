# yaml-language-server: $schema=../schemas/eval.schema.json
# The paper's long-horizon protocol (Table I) on the shipped buildings: retrieve a marker and a
# diet soda can in B1-B3, rearrange the reception chairs in B1; Inner Monologue, COME and
# BUMBLE; 10 trials per cell. The three marker tasks of a building share its row (seed k runs
# colour (k-1) mod 3); instruction variants cycle with the seed.
description: Table I of the paper — long-horizon trials, 10 per task and variant.
variants: [inner_monologue, come, bumble]
seeds: "1..10"
timeout_secs: 900
max_infrastructure_fraction: 0.2
rows:
  - { id: marker_b1, label: "Retrieve marker (B1)", tasks: [b1_marker_sky, b1_marker_grass, b1_marker_hearts] }
  - { id: marker_b2, label: "Retrieve marker (B2)", tasks: [b2_marker_sky, b2_marker_grass, b2_marker_hearts] }
  - { id: marker_b3, label: "Retrieve marker (B3)", tasks: [b3_marker_sky, b3_marker_grass, b3_marker_hearts] }
  - { id: soda_b1, label: "Retrieve soda can (B1)", tasks: [b1_diet_soda] }
  - { id: soda_b2, label: "Retrieve soda can (B2)", tasks: [b2_diet_soda] }
  - { id: soda_b3, label: "Retrieve soda can (B3)", tasks: [b3_diet_soda] }
  - { id: chairs_b1, label: "Rearrange chairs (B1)", tasks: [b1_chairs] }
