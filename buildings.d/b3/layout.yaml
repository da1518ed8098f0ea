# Two-floor teaching building: one north-south corridor, a main elevator at the south end and a freight elevator at the north end
# Source of maps/floor*.yaml|pgm: regenerate with
#   cargo run -p bumble-world --example gen_maps -- buildings.d/b3
# Coordinates are metres in the map frame (origin 0, 0). Rooms are [x0, y0, x1, y1]; their
# outlines become walls; openings cut gaps into walls; blocks are fixed obstacles.
floors:
  - id: 1
    size_m: [24.0, 30.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: corridor, rect: [10.8, 0.5, 13.2, 29.5] }
      - { name: reception, rect: [0.5, 0.5, 10.8, 8.0] }
      - { name: lounge, rect: [0.5, 8.0, 10.8, 16.0] }
      - { name: office_101, rect: [0.5, 16.0, 10.8, 25.2] }
      - { name: workshop, rect: [0.5, 27.0, 10.8, 29.5] }
      - { name: kitchen, rect: [13.2, 2.3, 23.5, 10.0] }
      - { name: storage, rect: [13.2, 10.0, 23.5, 17.0] }
      - { name: office_102, rect: [13.2, 17.0, 23.5, 29.5] }
      - { name: elevator_main_cab, rect: [13.2, 0.5, 15.0, 2.3] }
      - { name: elevator_freight_cab, rect: [9.0, 25.2, 10.8, 27.0] }
    openings:
      - { name: door_reception_1, from: [10.8, 2.75], to: [10.8, 5.75] }
      - { name: door_lounge_1, from: [10.8, 11.4], to: [10.8, 12.6] }
      - { name: door_office_101, from: [10.8, 20.0], to: [10.8, 21.2] }
      - { name: door_workshop_1, from: [10.8, 27.65], to: [10.8, 28.85] }
      - { name: door_kitchen_1, from: [13.2, 5.4], to: [13.2, 6.6] }
      - { name: door_storage_1, from: [13.2, 12.9], to: [13.2, 14.1] }
      - { name: door_office_102, from: [13.2, 22.4], to: [13.2, 23.6] }
      - { name: elevator_main, from: [13.2, 0.85], to: [13.2, 1.95] }
      - { name: elevator_freight, from: [10.8, 25.55], to: [10.8, 26.65] }
    blocks:
      - { name: pillar_lounge, rect: [4.0, 11.8, 4.4, 12.2] }
      - { name: counter_kitchen_1, rect: [22.9, 3.0, 23.4, 6.0] }
  - id: 2
    size_m: [24.0, 30.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: corridor, rect: [10.8, 0.5, 13.2, 29.5] }
      - { name: break_room, rect: [0.5, 0.5, 10.8, 8.0] }
      - { name: office_201, rect: [0.5, 8.0, 10.8, 16.0] }
      - { name: office_202, rect: [0.5, 16.0, 10.8, 25.2] }
      - { name: archive, rect: [0.5, 27.0, 10.8, 29.5] }
      - { name: kitchen, rect: [13.2, 2.3, 23.5, 10.0] }
      - { name: lab, rect: [13.2, 10.0, 23.5, 17.0] }
      - { name: office_203, rect: [13.2, 17.0, 23.5, 29.5] }
      - { name: elevator_main_cab, rect: [13.2, 0.5, 15.0, 2.3] }
      - { name: elevator_freight_cab, rect: [9.0, 25.2, 10.8, 27.0] }
    openings:
      - { name: door_break_room_2, from: [10.8, 3.65], to: [10.8, 4.85] }
      - { name: door_office_201, from: [10.8, 11.4], to: [10.8, 12.6] }
      - { name: door_office_202, from: [10.8, 20.0], to: [10.8, 21.2] }
      - { name: door_archive_2, from: [10.8, 27.65], to: [10.8, 28.85] }
      - { name: door_kitchen_2, from: [13.2, 5.4], to: [13.2, 6.6] }
      - { name: door_lab_2, from: [13.2, 12.9], to: [13.2, 14.1] }
      - { name: door_office_203, from: [13.2, 22.4], to: [13.2, 23.6] }
      - { name: elevator_main, from: [13.2, 0.85], to: [13.2, 1.95] }
      - { name: elevator_freight, from: [10.8, 25.55], to: [10.8, 26.65] }
