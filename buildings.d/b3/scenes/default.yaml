# yaml-language-server: $schema=../../../schemas/scene.schema.json
# Scene `default` of b3: 5-10 distractors; diet sodas on kitchen furniture, one marker per target
# colour on office desks, obstacles on corridor slots, doors that may be closed.
name: default
start:
  - { landmark: reception_1 }
  - { landmark: break_room_2 }
  - { landmark: office_102 }
doors:
  - { id: door_lounge_1, floor: 1, from: [10.8, 11.4], to: [10.8, 12.6], opens_with: left }
  - { id: door_office_101, floor: 1, from: [10.8, 20.0], to: [10.8, 21.2], opens_with: right }
  - { id: door_workshop_1, floor: 1, from: [10.8, 27.65], to: [10.8, 28.85], opens_with: left }
  - { id: door_kitchen_1, floor: 1, from: [13.2, 5.4], to: [13.2, 6.6], opens_with: right }
  - { id: door_storage_1, floor: 1, from: [13.2, 12.9], to: [13.2, 14.1], opens_with: left }
  - { id: door_office_102, floor: 1, from: [13.2, 22.4], to: [13.2, 23.6], opens_with: right }
  - { id: door_break_room_2, floor: 2, from: [10.8, 3.65], to: [10.8, 4.85], opens_with: left }
  - { id: door_office_201, floor: 2, from: [10.8, 11.4], to: [10.8, 12.6], opens_with: right }
  - { id: door_office_202, floor: 2, from: [10.8, 20.0], to: [10.8, 21.2], opens_with: left }
  - { id: door_archive_2, floor: 2, from: [10.8, 27.65], to: [10.8, 28.85], opens_with: right }
  - { id: door_kitchen_2, floor: 2, from: [13.2, 5.4], to: [13.2, 6.6], opens_with: left }
  - { id: door_lab_2, floor: 2, from: [13.2, 12.9], to: [13.2, 14.1], opens_with: right }
  - { id: door_office_203, floor: 2, from: [13.2, 22.4], to: [13.2, 23.6], opens_with: left }
furniture:
  - { id: reception_desk, kind: counter, floor: 1, center: [1.9, 4.25], size_m: [0.8, 2.2, 1.05], color: "#6b4f3a" }
  - { id: sofa_lounge_1, kind: sofa, floor: 1, center: [1.2, 12.0], size_m: [0.9, 2.0, 0.8], color: "#4a6fa5" }
  - { id: coffee_table_lounge_1, kind: table, floor: 1, center: [5.65, 10.0], size_m: [0.6, 1.0, 0.45], color: "#7a5230" }
  - { id: desk_office_101, kind: table, floor: 1, center: [1.5, 20.6], size_m: [0.8, 1.6, 0.75], color: "#8b6b4a" }
  - { id: shelf_workshop_1, kind: shelf, floor: 1, center: [1.0, 28.25], size_m: [0.4, 1.8, 1.6], color: "#9a9a9a" }
  - { id: counter_kitchen_1, kind: counter, floor: 1, center: [22.6, 6.0], size_m: [0.6, 2.4, 0.9], color: "#c9c2b8" }
  - { id: table_kitchen_1, kind: table, floor: 1, center: [18.87, 8.2], size_m: [0.8, 1.2, 0.75], color: "#a0522d" }
  - { id: shelf_storage_1, kind: shelf, floor: 1, center: [23.0, 13.5], size_m: [0.4, 1.8, 1.6], color: "#9a9a9a" }
  - { id: desk_office_102, kind: table, floor: 1, center: [22.5, 23.0], size_m: [0.8, 1.6, 0.75], color: "#8b6b4a" }
  - { id: sofa_break_room_2, kind: sofa, floor: 2, center: [1.2, 4.25], size_m: [0.9, 2.0, 0.8], color: "#4a6fa5" }
  - { id: coffee_table_break_room_2, kind: table, floor: 2, center: [5.65, 2.25], size_m: [0.6, 1.0, 0.45], color: "#7a5230" }
  - { id: desk_office_201, kind: table, floor: 2, center: [1.5, 12.0], size_m: [0.8, 1.6, 0.75], color: "#8b6b4a" }
  - { id: desk_office_202, kind: table, floor: 2, center: [1.5, 20.6], size_m: [0.8, 1.6, 0.75], color: "#8b6b4a" }
  - { id: shelf_archive_2, kind: shelf, floor: 2, center: [1.0, 28.25], size_m: [0.4, 1.8, 1.6], color: "#9a9a9a" }
  - { id: counter_kitchen_2, kind: counter, floor: 2, center: [22.6, 6.0], size_m: [0.6, 2.4, 0.9], color: "#c9c2b8" }
  - { id: table_kitchen_2, kind: table, floor: 2, center: [18.87, 8.2], size_m: [0.8, 1.2, 0.75], color: "#a0522d" }
  - { id: desk_lab_2, kind: table, floor: 2, center: [22.5, 13.5], size_m: [0.8, 1.6, 0.75], color: "#8b6b4a" }
  - { id: desk_office_203, kind: table, floor: 2, center: [22.5, 23.0], size_m: [0.8, 1.6, 0.75], color: "#8b6b4a" }
objects:
  - { id: vase, category: vase, shape: cylinder, size_m: [0.15, 0.15, 0.3], color: "#3a9ad9", on: reception_desk, at: [0.6, 0.0], tags: [graspable, fragile] }
random:
  - role: target
    count: [1, 2]
    pool:
      - { id: diet_cola, category: soda_can, label: DIET COLA, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#c8c8cc", attributes: { brand: cola, diet: "true" }, tags: [graspable] }
      - { id: coke_zero, category: soda_can, label: COKE ZERO, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#1a1a1a", attributes: { brand: coke, diet: "true" }, tags: [graspable] }
      - { id: diet_dr_pepper, category: soda_can, label: DIET DR PEPPER, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#d9d9d9", attributes: { brand: dr_pepper, diet: "true" }, tags: [graspable] }
      - { id: pepsi_max, category: soda_can, label: PEPSI MAX, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#0b1d4f", attributes: { brand: pepsi, diet: "true" }, tags: [graspable] }
    slots:
      - { on: counter_kitchen_1 }
      - { on: table_kitchen_1 }
      - { on: counter_kitchen_2 }
      - { on: table_kitchen_2 }
  - role: target
    count: [1, 1]
    pool:
      - { id: marker_blue, category: marker, label: CRAYOLA BLUE, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#1f5fff", attributes: { colour: blue, brand: crayola }, tags: [graspable] }
    slots:
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_lab_2 }
      - { on: desk_office_203 }
  - role: target
    count: [1, 1]
    pool:
      - { id: marker_green, category: marker, label: SHARPIE GREEN, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#1fa83a", attributes: { colour: green, brand: sharpie }, tags: [graspable] }
    slots:
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_lab_2 }
      - { on: desk_office_203 }
  - role: target
    count: [1, 1]
    pool:
      - { id: marker_red, category: marker, label: CRAYOLA RED, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#e0201b", attributes: { colour: red, brand: crayola }, tags: [graspable] }
    slots:
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_lab_2 }
      - { on: desk_office_203 }
  - role: distractors
    count: [5, 10]
    pool:
      - { id: coca_cola, category: soda_can, label: COCA-COLA, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#d0021b", attributes: { brand: coke, diet: "false" }, tags: [graspable] }
      - { id: dr_pepper, category: soda_can, label: DR PEPPER, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#6d0f1f", attributes: { brand: dr_pepper, diet: "false" }, tags: [graspable] }
      - { id: pepsi, category: soda_can, label: PEPSI, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#1f4fbf", attributes: { brand: pepsi, diet: "false" }, tags: [graspable] }
      - { id: sprite, category: soda_can, label: SPRITE, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#1e9c4a", attributes: { brand: sprite, diet: "false" }, tags: [graspable] }
      - { id: fanta, category: soda_can, label: FANTA, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#ff7f00", attributes: { brand: fanta, diet: "false" }, tags: [graspable] }
      - { id: cola, category: soda_can, label: COLA, shape: cylinder, size_m: [0.066, 0.066, 0.12], color: "#b3001b", attributes: { brand: cola, diet: "false" }, tags: [graspable] }
      - { id: mug, category: mug, shape: cylinder, size_m: [0.08, 0.08, 0.1], color: white, tags: [graspable] }
      - { id: water_glass, category: glass, shape: cylinder, size_m: [0.07, 0.07, 0.12], color: "#d8f0ff", tags: [graspable, fragile] }
      - { id: apple, category: apple, shape: cylinder, size_m: [0.08, 0.08, 0.08], color: red, tags: [graspable] }
      - { id: chips, category: snack, label: POTATO CHIPS, shape: box, size_m: [0.15, 0.06, 0.22], color: yellow, tags: [graspable] }
      - { id: notebook, category: notebook, shape: box, size_m: [0.21, 0.15, 0.02], color: "#3355aa", tags: [graspable] }
      - { id: pen, category: pen, label: BALLPOINT, shape: cylinder, size_m: [0.012, 0.012, 0.14], color: blue, attributes: { colour: blue }, tags: [graspable] }
      - { id: stapler, category: stapler, shape: box, size_m: [0.16, 0.05, 0.06], color: black, tags: [graspable] }
      - { id: water_bottle, category: water_bottle, label: SPRING WATER, shape: cylinder, size_m: [0.065, 0.065, 0.21], color: "#a8d8ff", tags: [graspable] }
      - { id: marker_black, category: marker, label: CRAYOLA BLACK, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#111111", attributes: { colour: black, brand: crayola }, tags: [graspable] }
      - { id: marker_orange, category: marker, label: CRAYOLA ORANGE, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#ff8c00", attributes: { colour: orange, brand: crayola }, tags: [graspable] }
      - { id: marker_purple, category: marker, label: CRAYOLA PURPLE, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#7b2fbe", attributes: { colour: purple, brand: crayola }, tags: [graspable] }
      - { id: marker_yellow, category: marker, label: SHARPIE YELLOW, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#ffd700", attributes: { colour: yellow, brand: sharpie }, tags: [graspable] }
    clutter_pool:
      # the paper's clutter categories the everyday pool lacks, drawn only at a clutter level
      - { id: paper_cup, category: cup, shape: cylinder, size_m: [0.08, 0.08, 0.1], color: white, tags: [graspable] }
      - { id: coffee_cup, category: cup, label: CAFE, shape: cylinder, size_m: [0.09, 0.09, 0.12], color: "#6f4e37", tags: [graspable] }
      - { id: tissue_box, category: box, label: TISSUES, shape: box, size_m: [0.22, 0.12, 0.09], color: "#7fb3d5", tags: [graspable] }
      - { id: small_box, category: box, shape: box, size_m: [0.16, 0.12, 0.1], color: "#b08850", tags: [graspable] }
      - { id: reserved_sign, category: sign, label: RESERVED, shape: box, size_m: [0.16, 0.05, 0.1], color: white, tags: [graspable] }
      - { id: wet_paint_sign, category: sign, label: WET PAINT, shape: box, size_m: [0.16, 0.05, 0.1], color: yellow, tags: [graspable] }
    slots:
      - { on: counter_kitchen_1 }
      - { on: table_kitchen_1 }
      - { on: counter_kitchen_2 }
      - { on: table_kitchen_2 }
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_lab_2 }
      - { on: desk_office_203 }
      - { on: coffee_table_lounge_1 }
      - { on: coffee_table_break_room_2 }
  - role: obstacle
    count: [0, 3]
    pool:
      - { id: corridor_chair, category: chair, shape: box, size_m: [0.5, 0.5, 0.9], color: "#555f6e", attributes: { area: corridor }, tags: [pushable] }
      - { id: wet_floor_sign, category: wet_floor_sign, label: CAUTION WET FLOOR, shape: box, size_m: [0.3, 0.3, 0.6], color: yellow, tags: [pushable, wet_floor_sign] }
      - { id: cardboard_box, category: box, shape: box, size_m: [0.5, 0.4, 0.4], color: "#b08850", tags: [pushable] }
    slots:
      - { floor: 1, at: [12.0, 9.75] }
      - { floor: 1, at: [12.0, 19.0] }
      - { floor: 1, at: [11.5, 20.6] }
      - { floor: 1, at: [12.5, 6.0] }
      - { floor: 1, at: [12.5, 23.0] }
      - { floor: 1, at: [11.28, 1.4] }
      - { floor: 1, at: [12.72, 26.1] }
      - { floor: 2, at: [12.0, 9.75] }
      - { floor: 2, at: [12.0, 19.0] }
      - { floor: 2, at: [11.5, 12.0] }
      - { floor: 2, at: [11.5, 20.6] }
      - { floor: 2, at: [12.5, 6.0] }
      - { floor: 2, at: [12.5, 23.0] }
      - { floor: 2, at: [11.28, 1.4] }
      - { floor: 2, at: [12.72, 26.1] }
  - role: door
    count: [0, 2]
    doors: [door_office_101, door_kitchen_1, door_office_102, door_office_201, door_office_202, door_kitchen_2, door_office_203]
elevator_panels:
  - { elevator: main, floor: 1, at: [13.08, 2.25] }
  - { elevator: main, floor: 2, at: [13.08, 2.25] }
  - { elevator: freight, floor: 1, at: [10.92, 26.95] }
  - { elevator: freight, floor: 2, at: [10.92, 26.95] }
state:
  "light.kitchen_1": "on"
  "light.kitchen_2": "on"
