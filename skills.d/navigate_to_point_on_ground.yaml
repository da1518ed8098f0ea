# yaml-language-server: $schema=../schemas/skill.schema.json
# NavigateNearObj (paper appendix): traverse near an object visible to the robot.
name: navigate_to_point_on_ground
arguments: object
description: >-
  Moves the robot to a point near the selected object. This skill can be used to move to a
  point in the room to perform a task, example, navigating near the toaster to make a toast.
parameters:
  object:
    generator: segments
    query: all objects
    description: The object to move next to.
executor:
  primitive: navigate_near
  args:
    object: "{{ object }}"
