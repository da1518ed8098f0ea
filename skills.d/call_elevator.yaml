# yaml-language-server: $schema=../schemas/skill.schema.json
# CallElevator (paper appendix): press a call button (GSAM query `buttons`), then move inside.
name: call_elevator
arguments: button position depending whether you want to go to a floor above or below.
description: >-
  Equips the robot with calling the elevator capability. The robot will push the button
  selected in the argument to call the elevator in the current floor. The subtask must indicate
  the current floor number and the destination floor number to go to. Example: 'Go to the
  second floor from first floor.'
parameters:
  button:
    generator: segments
    query: buttons
    description: The call button to press (up or down).
guards:
  max_distance_m: 1.5
executor:
  primitive: press_button
  args:
    button: "{{ button }}"
    action: call
