# Three-floor office building: one east-west corridor per floor, reception, lounge and shower room on the ground floor, kitchen on every floor, art studio on floor 3
# Source of maps/floor*.yaml|pgm: regenerate with
#   cargo run -p bumble-world --example gen_maps -- buildings.d/b1
# Coordinates are metres in the map frame (origin 0, 0). Rooms are [x0, y0, x1, y1]; their
# outlines become walls; openings cut gaps into walls; blocks are fixed obstacles.
floors:
  - id: 1
    size_m: [30.0, 16.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: corridor, rect: [0.5, 7.0, 29.5, 9.4] }
      - { name: reception, rect: [0.5, 0.5, 10.0, 7.0] }
      - { name: lounge, rect: [10.0, 0.5, 17.0, 7.0] }
      - { name: shower_room, rect: [17.0, 0.5, 22.0, 7.0] }
      - { name: storage, rect: [22.0, 0.5, 29.5, 7.0] }
      - { name: kitchen, rect: [5.0, 9.4, 13.0, 15.5] }
      - { name: office_101, rect: [13.0, 9.4, 21.0, 15.5] }
      - { name: office_102, rect: [21.0, 9.4, 29.5, 15.5] }
      - { name: elevator_main_cab, rect: [2.0, 9.4, 3.8, 11.2] }
    openings:
      - { name: door_reception_1, from: [4.0, 7.0], to: [7.0, 7.0] }
      - { name: door_lounge_1, from: [12.9, 7.0], to: [14.1, 7.0] }
      - { name: door_shower_room_1, from: [18.9, 7.0], to: [20.1, 7.0] }
      - { name: door_storage_1, from: [25.15, 7.0], to: [26.35, 7.0] }
      - { name: door_kitchen_1, from: [8.4, 9.4], to: [9.6, 9.4] }
      - { name: door_office_101, from: [16.4, 9.4], to: [17.6, 9.4] }
      - { name: door_office_102, from: [24.65, 9.4], to: [25.85, 9.4] }
      - { name: elevator_main, from: [2.35, 9.4], to: [3.45, 9.4] }
    blocks:
      - { name: pillar_reception, rect: [8.6, 2.0, 9.0, 2.4] }
      - { name: counter_kitchen_1, rect: [5.2, 14.9, 8.0, 15.4] }
  - id: 2
    size_m: [30.0, 16.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: corridor, rect: [0.5, 7.0, 29.5, 9.4] }
      - { name: break_room, rect: [0.5, 0.5, 8.0, 7.0] }
      - { name: office_201, rect: [8.0, 0.5, 15.0, 7.0] }
      - { name: office_202, rect: [15.0, 0.5, 22.0, 7.0] }
      - { name: conference_room, rect: [22.0, 0.5, 29.5, 7.0] }
      - { name: kitchen, rect: [5.0, 9.4, 14.0, 15.5] }
      - { name: lounge, rect: [14.0, 9.4, 22.0, 15.5] }
      - { name: storage, rect: [22.0, 9.4, 29.5, 15.5] }
      - { name: elevator_main_cab, rect: [2.0, 9.4, 3.8, 11.2] }
    openings:
      - { name: door_break_room_2, from: [3.65, 7.0], to: [4.85, 7.0] }
      - { name: door_office_201, from: [10.9, 7.0], to: [12.1, 7.0] }
      - { name: door_office_202, from: [17.9, 7.0], to: [19.1, 7.0] }
      - { name: door_conference_room_2, from: [25.15, 7.0], to: [26.35, 7.0] }
      - { name: door_kitchen_2, from: [8.9, 9.4], to: [10.1, 9.4] }
      - { name: door_lounge_2, from: [17.4, 9.4], to: [18.6, 9.4] }
      - { name: door_storage_2, from: [25.15, 9.4], to: [26.35, 9.4] }
      - { name: elevator_main, from: [2.35, 9.4], to: [3.45, 9.4] }
    blocks:
      - { name: counter_kitchen_2, rect: [5.2, 14.9, 8.5, 15.4] }
  - id: 3
    size_m: [30.0, 16.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: corridor, rect: [0.5, 7.0, 29.5, 9.4] }
      - { name: art_studio, rect: [0.5, 0.5, 9.0, 7.0] }
      - { name: office_301, rect: [9.0, 0.5, 16.0, 7.0] }
      - { name: office_302, rect: [16.0, 0.5, 23.0, 7.0] }
      - { name: print_room, rect: [23.0, 0.5, 29.5, 7.0] }
      - { name: kitchen, rect: [5.0, 9.4, 13.0, 15.5] }
      - { name: lounge, rect: [13.0, 9.4, 21.0, 15.5] }
      - { name: storage, rect: [21.0, 9.4, 29.5, 15.5] }
      - { name: elevator_main_cab, rect: [2.0, 9.4, 3.8, 11.2] }
    openings:
      - { name: door_art_studio_3, from: [4.4, 7.0], to: [5.6, 7.0] }
      - { name: door_office_301, from: [11.9, 7.0], to: [13.1, 7.0] }
      - { name: door_office_302, from: [18.9, 7.0], to: [20.1, 7.0] }
      - { name: door_print_room_3, from: [25.65, 7.0], to: [26.85, 7.0] }
      - { name: door_kitchen_3, from: [8.4, 9.4], to: [9.6, 9.4] }
      - { name: door_lounge_3, from: [16.4, 9.4], to: [17.6, 9.4] }
      - { name: door_storage_3, from: [24.65, 9.4], to: [25.85, 9.4] }
      - { name: elevator_main, from: [2.35, 9.4], to: [3.45, 9.4] }
