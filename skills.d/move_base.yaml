# yaml-language-server: $schema=../schemas/skill.schema.json
# MoveBase (paper appendix): adjust the base by 30 cm in one of four directions.
name: move_base
arguments: direction
description: >-
  Moves the robot base either forward, backward, left, or right by 0.3 meters, w.r.t. the
  camera view. This skill should only be used to adjust the base of the robot in the final few
  meters of navigation and not to traverse between rooms.
parameters:
  direction:
    generator: base_offsets
    step_m: 0.3
    directions: [forward, backward, left, right]
    description: Where the base ends up; each arrow ends at the pose after the move.
    description_text_only: Where the base ends up after the move.
executor:
  primitive: move_base_relative
  args:
    direction: "{{ direction }}"
