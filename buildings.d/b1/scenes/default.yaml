# yaml-language-server: $schema=../../../schemas/scene.schema.json
# Scene `default` of b1: 5-10 distractors; diet sodas on kitchen furniture, one marker per target
# colour on office desks, obstacles on corridor slots, doors that may be closed.
name: default
start:
  - { landmark: reception_1 }
  - { landmark: lounge_2 }
  - { landmark: office_301 }
doors:
  - { id: door_lounge_1, floor: 1, from: [12.9, 7.0], to: [14.1, 7.0], opens_with: left }
  - { id: door_shower_room_1, floor: 1, from: [18.9, 7.0], to: [20.1, 7.0], opens_with: right }
  - { id: door_storage_1, floor: 1, from: [25.15, 7.0], to: [26.35, 7.0], opens_with: left }
  - { id: door_kitchen_1, floor: 1, from: [8.4, 9.4], to: [9.6, 9.4], opens_with: right }
  - { id: door_office_101, floor: 1, from: [16.4, 9.4], to: [17.6, 9.4], opens_with: left }
  - { id: door_office_102, floor: 1, from: [24.65, 9.4], to: [25.85, 9.4], opens_with: right }
  - { id: door_break_room_2, floor: 2, from: [3.65, 7.0], to: [4.85, 7.0], opens_with: left }
  - { id: door_office_201, floor: 2, from: [10.9, 7.0], to: [12.1, 7.0], opens_with: right }
  - { id: door_office_202, floor: 2, from: [17.9, 7.0], to: [19.1, 7.0], opens_with: left }
  - { id: door_conference_room_2, floor: 2, from: [25.15, 7.0], to: [26.35, 7.0], opens_with: right }
  - { id: door_kitchen_2, floor: 2, from: [8.9, 9.4], to: [10.1, 9.4], opens_with: left }
  - { id: door_lounge_2, floor: 2, from: [17.4, 9.4], to: [18.6, 9.4], opens_with: right }
  - { id: door_storage_2, floor: 2, from: [25.15, 9.4], to: [26.35, 9.4], opens_with: left }
  - { id: door_art_studio_3, floor: 3, from: [4.4, 7.0], to: [5.6, 7.0], opens_with: right }
  - { id: door_office_301, floor: 3, from: [11.9, 7.0], to: [13.1, 7.0], opens_with: left }
  - { id: door_office_302, floor: 3, from: [18.9, 7.0], to: [20.1, 7.0], opens_with: right }
  - { id: door_print_room_3, floor: 3, from: [25.65, 7.0], to: [26.85, 7.0], opens_with: left }
  - { id: door_kitchen_3, floor: 3, from: [8.4, 9.4], to: [9.6, 9.4], opens_with: right }
  - { id: door_lounge_3, floor: 3, from: [16.4, 9.4], to: [17.6, 9.4], opens_with: left }
  - { id: door_storage_3, floor: 3, from: [24.65, 9.4], to: [25.85, 9.4], opens_with: right }
furniture:
  - { id: reception_desk, kind: counter, floor: 1, center: [5.5, 1.9], size_m: [2.2, 0.8, 1.05], color: "#6b4f3a" }
  - { id: sofa_lounge_1, kind: sofa, floor: 1, center: [13.5, 1.2], size_m: [2.0, 0.9, 0.8], color: "#4a6fa5" }
  - { id: coffee_table_lounge_1, kind: table, floor: 1, center: [11.5, 3.75], size_m: [1.0, 0.6, 0.45], color: "#7a5230" }
  - { id: shelf_shower_room_1, kind: shelf, floor: 1, center: [19.5, 0.9], size_m: [1.4, 0.4, 1.2], color: "#e0e0e0" }
  - { id: bench_shower_room_1, kind: bench, floor: 1, center: [20.9, 3.75], size_m: [1.2, 0.4, 0.45], color: "#c0a080" }
  - { id: shelf_storage_1, kind: shelf, floor: 1, center: [25.75, 1.0], size_m: [1.8, 0.4, 1.6], color: "#9a9a9a" }
  - { id: counter_kitchen_1, kind: counter, floor: 1, center: [9.0, 14.6], size_m: [2.4, 0.6, 0.9], color: "#c9c2b8" }
  - { id: table_kitchen_1, kind: table, floor: 1, center: [11.2, 12.76], size_m: [1.2, 0.8, 0.75], color: "#a0522d" }
  - { id: desk_office_101, kind: table, floor: 1, center: [17.0, 14.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: desk_office_102, kind: table, floor: 1, center: [25.25, 14.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: sofa_break_room_2, kind: sofa, floor: 2, center: [4.25, 1.2], size_m: [2.0, 0.9, 0.8], color: "#4a6fa5" }
  - { id: coffee_table_break_room_2, kind: table, floor: 2, center: [2.25, 3.75], size_m: [1.0, 0.6, 0.45], color: "#7a5230" }
  - { id: desk_office_201, kind: table, floor: 2, center: [11.5, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: desk_office_202, kind: table, floor: 2, center: [18.5, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: desk_conference_room_2, kind: table, floor: 2, center: [25.75, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: counter_kitchen_2, kind: counter, floor: 2, center: [9.5, 14.6], size_m: [2.4, 0.6, 0.9], color: "#c9c2b8" }
  - { id: table_kitchen_2, kind: table, floor: 2, center: [11.7, 12.76], size_m: [1.2, 0.8, 0.75], color: "#a0522d" }
  - { id: sofa_lounge_2, kind: sofa, floor: 2, center: [18.0, 14.8], size_m: [2.0, 0.9, 0.8], color: "#4a6fa5" }
  - { id: coffee_table_lounge_2, kind: table, floor: 2, center: [16.0, 12.45], size_m: [1.0, 0.6, 0.45], color: "#7a5230" }
  - { id: shelf_storage_2, kind: shelf, floor: 2, center: [25.75, 15.0], size_m: [1.8, 0.4, 1.6], color: "#9a9a9a" }
  - { id: desk_art_studio_3, kind: table, floor: 3, center: [5.0, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: desk_office_301, kind: table, floor: 3, center: [12.5, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: desk_office_302, kind: table, floor: 3, center: [19.5, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: desk_print_room_3, kind: table, floor: 3, center: [26.25, 1.5], size_m: [1.6, 0.8, 0.75], color: "#8b6b4a" }
  - { id: counter_kitchen_3, kind: counter, floor: 3, center: [9.0, 14.6], size_m: [2.4, 0.6, 0.9], color: "#c9c2b8" }
  - { id: table_kitchen_3, kind: table, floor: 3, center: [11.2, 12.76], size_m: [1.2, 0.8, 0.75], color: "#a0522d" }
  - { id: sofa_lounge_3, kind: sofa, floor: 3, center: [17.0, 14.8], size_m: [2.0, 0.9, 0.8], color: "#4a6fa5" }
  - { id: coffee_table_lounge_3, kind: table, floor: 3, center: [15.0, 12.45], size_m: [1.0, 0.6, 0.45], color: "#7a5230" }
  - { id: shelf_storage_3, kind: shelf, floor: 3, center: [25.25, 15.0], size_m: [1.8, 0.4, 1.6], color: "#9a9a9a" }
objects:
  - { id: vase, category: vase, shape: cylinder, size_m: [0.15, 0.15, 0.3], color: "#3a9ad9", on: reception_desk, at: [0.6, 0.0], tags: [graspable, fragile] }
  - { id: reception_chair_1, category: chair, shape: box, size_m: [0.5, 0.5, 0.9], color: "#2f4f6f", floor: 1, at: [2.2, 3.1], yaw_rad: 0.4, attributes: { area: reception }, tags: [pushable] }
  - { id: reception_chair_2, category: chair, shape: box, size_m: [0.5, 0.5, 0.9], color: "#2f4f6f", floor: 1, at: [3.6, 1.6], yaw_rad: 1.2, attributes: { area: reception }, tags: [pushable] }
  - { id: reception_chair_3, category: chair, shape: box, size_m: [0.5, 0.5, 0.9], color: "#2f4f6f", floor: 1, at: [6.9, 2.4], yaw_rad: -0.7, attributes: { area: reception }, tags: [pushable] }
  - { id: reception_chair_4, category: chair, shape: box, size_m: [0.5, 0.5, 0.9], color: "#2f4f6f", floor: 1, at: [6.4, 3.7], yaw_rad: 2.6, attributes: { area: reception }, tags: [pushable] }
  - { id: towel, category: towel, label: BATH TOWEL, shape: box, size_m: [0.3, 0.2, 0.08], color: white, on: shelf_shower_room_1, at: [-0.4, 0.0], attributes: { material: cotton }, tags: [graspable, absorbent] }
  - { id: sponge, category: sponge, shape: box, size_m: [0.11, 0.07, 0.04], color: yellow, on: shelf_shower_room_1, at: [0.0, 0.0], tags: [graspable, absorbent] }
  - { id: rice_bag, category: rice, label: WHITE RICE 1KG, shape: box, size_m: [0.14, 0.08, 0.2], color: "#f2efe6", on: shelf_shower_room_1, at: [0.4, 0.0], tags: [graspable, desiccant] }
  - { id: silica_gel, category: silica_gel, label: SILICA GEL, shape: box, size_m: [0.08, 0.02, 0.1], color: "#e8e8ff", on: shelf_shower_room_1, at: [0.55, 0.0], tags: [graspable, desiccant] }
  - { id: shampoo, category: bottle, label: SHAMPOO, shape: cylinder, size_m: [0.06, 0.06, 0.2], color: "#66cc99", on: shelf_shower_room_1, at: [-0.6, 0.0], tags: [graspable] }
  - { id: hair_dryer, category: hair_dryer, shape: box, size_m: [0.25, 0.09, 0.22], color: black, on: shelf_shower_room_1, at: [0.2, 0.0], tags: [graspable] }
  - { id: mop, category: mop, shape: cylinder, size_m: [0.3, 0.3, 1.3], color: "#2266aa", floor: 1, at: [18.0, 3.75], tags: [graspable, absorbent] }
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
      - { on: counter_kitchen_3 }
      - { on: table_kitchen_3 }
  - role: target
    count: [1, 1]
    pool:
      - { id: marker_blue, category: marker, label: CRAYOLA BLUE, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#1f5fff", attributes: { colour: blue, brand: crayola }, tags: [graspable] }
    slots:
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_conference_room_2 }
      - { on: desk_art_studio_3 }
      - { on: desk_office_301 }
      - { on: desk_office_302 }
      - { on: desk_print_room_3 }
  - role: target
    count: [1, 1]
    pool:
      - { id: marker_green, category: marker, label: SHARPIE GREEN, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#1fa83a", attributes: { colour: green, brand: sharpie }, tags: [graspable] }
    slots:
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_conference_room_2 }
      - { on: desk_art_studio_3 }
      - { on: desk_office_301 }
      - { on: desk_office_302 }
      - { on: desk_print_room_3 }
  - role: target
    count: [1, 1]
    pool:
      - { id: marker_red, category: marker, label: CRAYOLA RED, shape: cylinder, size_m: [0.02, 0.02, 0.14], color: "#e0201b", attributes: { colour: red, brand: crayola }, tags: [graspable] }
    slots:
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_conference_room_2 }
      - { on: desk_art_studio_3 }
      - { on: desk_office_301 }
      - { on: desk_office_302 }
      - { on: desk_print_room_3 }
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
      - { on: counter_kitchen_3 }
      - { on: table_kitchen_3 }
      - { on: desk_office_101 }
      - { on: desk_office_102 }
      - { on: desk_office_201 }
      - { on: desk_office_202 }
      - { on: desk_conference_room_2 }
      - { on: desk_art_studio_3 }
      - { on: desk_office_301 }
      - { on: desk_office_302 }
      - { on: desk_print_room_3 }
      - { on: coffee_table_lounge_1 }
      - { on: coffee_table_break_room_2 }
      - { on: coffee_table_lounge_2 }
      - { on: coffee_table_lounge_3 }
  - role: obstacle
    count: [0, 3]
    pool:
      - { id: corridor_chair, category: chair, shape: box, size_m: [0.5, 0.5, 0.9], color: "#555f6e", attributes: { area: corridor }, tags: [pushable] }
      - { id: wet_floor_sign, category: wet_floor_sign, label: CAUTION WET FLOOR, shape: box, size_m: [0.3, 0.3, 0.6], color: yellow, tags: [pushable, wet_floor_sign] }
      - { id: cardboard_box, category: box, shape: box, size_m: [0.5, 0.4, 0.4], color: "#b08850", tags: [pushable] }
    slots:
      - { floor: 1, at: [11.25, 8.2] }
      - { floor: 1, at: [19.0, 8.2] }
      - { floor: 1, at: [19.5, 7.7] }
      - { floor: 1, at: [9.0, 8.7] }
      - { floor: 1, at: [17.0, 8.7] }
      - { floor: 1, at: [25.25, 8.7] }
      - { floor: 1, at: [2.9, 7.48] }
      - { floor: 2, at: [11.25, 8.2] }
      - { floor: 2, at: [19.0, 8.2] }
      - { floor: 2, at: [11.5, 7.7] }
      - { floor: 2, at: [18.5, 7.7] }
      - { floor: 2, at: [9.5, 8.7] }
      - { floor: 2, at: [2.9, 7.48] }
      - { floor: 3, at: [11.25, 8.2] }
      - { floor: 3, at: [19.0, 8.2] }
      - { floor: 3, at: [5.0, 7.7] }
      - { floor: 3, at: [12.5, 7.7] }
      - { floor: 3, at: [19.5, 7.7] }
      - { floor: 3, at: [9.0, 8.7] }
      - { floor: 3, at: [2.9, 7.48] }
  - role: door
    count: [0, 2]
    doors: [door_shower_room_1, door_kitchen_1, door_office_101, door_office_102, door_office_201, door_office_202, door_kitchen_2, door_art_studio_3, door_office_301, door_office_302, door_kitchen_3]
elevator_panels:
  - { elevator: main, floor: 1, at: [3.75, 9.28] }
  - { elevator: main, floor: 2, at: [3.75, 9.28] }
  - { elevator: main, floor: 3, at: [3.75, 9.28] }
state:
  "light.kitchen_1": "on"
  "light.kitchen_2": "on"
  "light.kitchen_3": "on"
