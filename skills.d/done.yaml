# yaml-language-server: $schema=../schemas/skill.schema.json
# Ends the trial: the VLM selects it when the instruction is fulfilled.
name: done
arguments: none
description: >-
  Ends the task. Select it only when the instruction has been fully carried out (for example
  the requested object is in the robot's gripper), or when it cannot be carried out at all.
executor:
  primitive: done
