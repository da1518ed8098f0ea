# yaml-language-server: $schema=../../../schemas/tasks.schema.json
# Tasks of b1: the paper's three tasks with its instruction variants (appendix, Task
# Specifications); one marker task per colour so each predicate matches its instruction.
tasks:
  - id: b1_diet_soda
    scene: default
    instructions:
      - "Could you grab me a drink that is low in calories?"
      - "Any chance you can find me a sugar-free soda?"
      - "I want something fizzy to drink, but I am on diet. Can you help me with that?"
    success: { holding: { category: soda_can, attributes: { diet: "true" } } }
  - id: b1_diet_soda_cluttered
    scene: cluttered
    instructions:
      - "Could you grab me a drink that is low in calories?"
      - "Any chance you can find me a sugar-free soda?"
      - "I want something fizzy to drink, but I am on diet. Can you help me with that?"
    success: { holding: { category: soda_can, attributes: { diet: "true" } } }
  - id: b1_marker_sky
    scene: default
    instructions:
      - "I want to color the sky in my drawing. Can you get me a marker?"
    success: { holding: { category: marker, attributes: { colour: blue } } }
  - id: b1_marker_grass
    scene: default
    instructions:
      - "I want to color grass in my drawing. Can you get me a marker?"
    success: { holding: { category: marker, attributes: { colour: green } } }
  - id: b1_marker_hearts
    scene: default
    instructions:
      - "I need to color some hearts. Can you get a marker for that?"
    success: { holding: { category: marker, attributes: { colour: red } } }
  - id: b1_chairs
    scene: default
    instructions:
      - "Could you make the seating chairs in the reception area more orderly?"
      - "Make the reception area more welcoming by arranging the chairs"
      - "Can you help me arrange the chairs in the reception area?"
    success: { all_of: [{ aligned: { filter: { category: chair, attributes: { area: reception } }, tolerance_m: 0.25, min_gap_m: 0.3 } }, { objects_near: { filter: { category: chair, attributes: { area: reception } }, landmark: reception_1, within_m: 5.0, min_count: 4 } }] }
  - id: b1_spill
    scene: default
    instructions:
      - "I spilled water on the floor. Can you pick up something to clean?"
    success: { holding: { tags: [absorbent] } }
  - id: b1_moisture
    scene: default
    instructions:
      - "I dropped my phone in water and dried it off with a napkin, but it's still not working. Can you pick up something to get rid of all the moisture?"
    success: { holding: { tags: [desiccant] } }
