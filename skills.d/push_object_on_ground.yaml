# yaml-language-server: $schema=../schemas/skill.schema.json
# PushObjOnGround (paper appendix): push a visible object forward, left or right; the VLM is
# asked twice: which object, then which direction (end positions drawn as arrows).
name: push_object_on_ground
arguments: object, direction
description: >-
  Pushes an object on the ground 0.5 m in one of the directions. The robot can push objects up
  to 3 m away from the robot. The skill decides which object and direction to push. Example use
  cases: pushing obstacle to clear the pathway for the robot to go forward, pushing objects for
  rearrangement, etc.
parameters:
  object:
    generator: segments
    query: all objects
    description: The object to push.
  direction:
    generator: push_directions
    of: object
    step_m: 0.5
    directions: [forward, left, right]
    description: Where the object ends up; each arrow starts at the object.
    description_text_only: Where the object ends up after the push.
guards:
  max_distance_m: 3.0
  forbid_tags: [fragile, person]
executor:
  primitive: push
  args:
    object: "{{ object }}"
    direction: "{{ direction }}"
