# yaml-language-server: $schema=../schemas/skill.schema.json
# UseElevator (paper appendix): press the floor button inside the cab, then move outside.
name: use_elevator
arguments: button position of the floor to go to.
description: >-
  Equips the robot with using elevator capabilities. The robot will push the button selected in
  the argument. This skill is used to change the floor of the robot after calling the elevator.
  The subtask must indicate the desired floor number to go to.
parameters:
  button:
    generator: segments
    query: buttons
    description: The floor button to press inside the elevator.
guards:
  max_distance_m: 1.5
executor:
  primitive: press_button
  args:
    button: "{{ button }}"
    action: ride
