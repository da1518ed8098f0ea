# yaml-language-server: $schema=../schemas/skill.schema.json
# Pickup (paper appendix): pick up an object with the left arm.
name: pick_up_object
arguments: object_of_interest
description: >-
  pick_up_object skill moves its arms to pick up object_of_interest. The pick_up_object skill
  can only pick up objects within arm reach (0.7 m from the base) and does not control the
  robot base. The robot cannot pick up heavy objects like chairs, tables, etc.
parameters:
  object_of_interest:
    generator: segments
    query: all objects
    description: The object to pick up.
guards:
  max_distance_m: 1.5
  forbid_tags: [fragile, person, wet_floor_sign]
executor:
  primitive: pick
  args:
    object: "{{ object_of_interest }}"
