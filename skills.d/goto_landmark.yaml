# yaml-language-server: $schema=../schemas/skill.schema.json
# GoToLandmark (paper appendix): navigate between locations on the same floor using the
# topological visual map; the VLM sees the floor's landmark images as lettered tiles.
name: goto_landmark
arguments: Selected landmark image from the environment from various options.
description: >-
  Navigates to the landmark in the environment. For instance, bedroom, kitchen, tool shop, etc.
text_only:
  arguments: The landmark to go to, one of the landmarks of the current floor.
parameters:
  landmark:
    generator: landmarks
    description: The landmark (goal image) to navigate to, on the current floor.
    description_text_only: The landmark to navigate to, on the current floor.
executor:
  primitive: navigate_to_pose
  args:
    target: "{{ landmark }}"
