# yaml-language-server: $schema=../schemas/skill.schema.json
# OpenDoor (paper appendix): open a push door with the left or right arm; two marks at fixed
# image positions (central left, central right).
name: open_door
arguments: door_side
description: >-
  Opens the door by pushing on a certain side of the door (left or right). The robot moves
  forward with its door_side arm out to push open the door.
parameters:
  door_side:
    generator: fixed_marks
    marks:
      - { id: left, explanation: push the left side of the door with the left arm, x_frac: 0.3, y_frac: 0.5 }
      - { id: right, explanation: push the right side of the door with the right arm, x_frac: 0.7, y_frac: 0.5 }
    description: The side of the door to push.
executor:
  primitive: open_door
  args:
    side: "{{ door_side }}"
