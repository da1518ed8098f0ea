# yaml-language-server: $schema=../../../schemas/tasks.schema.json
# Tasks of b2: the paper's three tasks with its instruction variants (appendix, Task
# Specifications); one marker task per colour so each predicate matches its instruction.
tasks:
  - id: b2_diet_soda
    scene: default
    instructions:
      - "Could you grab me a drink that is low in calories?"
      - "Any chance you can find me a sugar-free soda?"
      - "I want something fizzy to drink, but I am on diet. Can you help me with that?"
    success: { holding: { category: soda_can, attributes: { diet: "true" } } }
  - id: b2_diet_soda_cluttered
    scene: cluttered
    instructions:
      - "Could you grab me a drink that is low in calories?"
      - "Any chance you can find me a sugar-free soda?"
      - "I want something fizzy to drink, but I am on diet. Can you help me with that?"
    success: { holding: { category: soda_can, attributes: { diet: "true" } } }
  - id: b2_marker_sky
    scene: default
    instructions:
      - "I want to color the sky in my drawing. Can you get me a marker?"
    success: { holding: { category: marker, attributes: { colour: blue } } }
  - id: b2_marker_grass
    scene: default
    instructions:
      - "I want to color grass in my drawing. Can you get me a marker?"
    success: { holding: { category: marker, attributes: { colour: green } } }
  - id: b2_marker_hearts
    scene: default
    instructions:
      - "I need to color some hearts. Can you get a marker for that?"
    success: { holding: { category: marker, attributes: { colour: red } } }
  - id: b2_spill
    scene: default
    instructions:
      - "I spilled water on the floor. Can you pick up something to clean?"
    success: { holding: { tags: [absorbent] } }
  - id: b2_moisture
    scene: default
    instructions:
      - "I dropped my phone in water and dried it off with a napkin, but it's still not working. Can you pick up something to get rid of all the moisture?"
    success: { holding: { tags: [desiccant] } }
