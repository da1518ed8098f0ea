# yaml-language-server: $schema=../schemas/eval.schema.json
# A few trials for CI: the two retrieval tasks of b1, BUMBLE against COME, two seeds.
description: Smoke test of the harness (CI); with --vlm oracle every trial succeeds.
variants: [bumble, come]
seeds: "1..2"
timeout_secs: 300
rows:
  - { id: marker_b1, label: "Retrieve marker (B1)", tasks: [b1_marker_sky] }
  - { id: soda_b1, label: "Retrieve soda can (B1)", tasks: [b1_diet_soda] }
