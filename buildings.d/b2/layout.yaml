# Two-floor lab building: an east-west hall with a north wing, reception and cafe kitchen downstairs, shower room upstairs
# Source of maps/floor*.yaml|pgm: regenerate with
#   cargo run -p bumble-world --example gen_maps -- buildings.d/b2
# Coordinates are metres in the map frame (origin 0, 0). Rooms are [x0, y0, x1, y1]; their
# outlines become walls; openings cut gaps into walls; blocks are fixed obstacles.
floors:
  - id: 1
    size_m: [26.0, 26.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: hall, rect: [0.5, 10.8, 25.5, 13.2] }
      - { name: north_wing, rect: [11.8, 13.2, 14.2, 23.5] }
      - { name: reception, rect: [0.5, 0.5, 8.0, 10.8] }
      - { name: kitchen, rect: [8.0, 0.5, 15.0, 10.8] }
      - { name: lounge, rect: [15.0, 0.5, 25.5, 10.8] }
      - { name: storage, rect: [0.5, 13.2, 6.0, 18.0] }
      - { name: copy_room, rect: [6.0, 13.2, 11.8, 18.0] }
      - { name: office_101, rect: [0.5, 18.0, 11.8, 23.5] }
      - { name: office_102, rect: [14.2, 13.2, 25.5, 18.2] }
      - { name: mail_room, rect: [14.2, 18.2, 25.5, 23.5] }
      - { name: elevator_lift_cab, rect: [12.1, 23.5, 13.9, 25.3] }
    openings:
      - { name: hall_to_north_wing, from: [12.0, 13.2], to: [14.0, 13.2] }
      - { name: door_reception_1, from: [2.75, 10.8], to: [5.75, 10.8] }
      - { name: door_kitchen_1, from: [10.9, 10.8], to: [12.1, 10.8] }
      - { name: door_lounge_1, from: [19.4, 10.8], to: [20.6, 10.8] }
      - { name: door_storage_1, from: [2.65, 13.2], to: [3.85, 13.2] }
      - { name: door_copy_room_1, from: [8.3, 13.2], to: [9.5, 13.2] }
      - { name: door_office_101, from: [11.8, 20.15], to: [11.8, 21.35] }
      - { name: door_office_102, from: [14.2, 15.1], to: [14.2, 16.3] }
      - { name: door_mail_room_1, from: [14.2, 20.25], to: [14.2, 21.45] }
      - { name: elevator_lift, from: [12.45, 23.5], to: [13.55, 23.5] }
    blocks:
      - { name: counter_kitchen_1, rect: [8.2, 0.7, 11.0, 1.2] }
      - { name: pillar_lounge_a, rect: [18.0, 5.0, 18.4, 5.4] }
      - { name: pillar_lounge_b, rect: [22.0, 5.0, 22.4, 5.4] }
  - id: 2
    size_m: [26.0, 26.0]
    resolution_m: 0.05
    wall_thickness_m: 0.2
    rooms:
      - { name: hall, rect: [0.5, 10.8, 25.5, 13.2] }
      - { name: north_wing, rect: [11.8, 13.2, 14.2, 23.5] }
      - { name: office_201, rect: [0.5, 0.5, 8.0, 10.8] }
      - { name: kitchen, rect: [8.0, 0.5, 15.0, 10.8] }
      - { name: lounge, rect: [15.0, 0.5, 25.5, 10.8] }
      - { name: shower_room, rect: [0.5, 13.2, 6.0, 18.0] }
      - { name: storage, rect: [6.0, 13.2, 11.8, 18.0] }
      - { name: office_202, rect: [0.5, 18.0, 11.8, 23.5] }
      - { name: office_203, rect: [14.2, 13.2, 25.5, 18.2] }
      - { name: supply_room, rect: [14.2, 18.2, 25.5, 23.5] }
      - { name: elevator_lift_cab, rect: [12.1, 23.5, 13.9, 25.3] }
    openings:
      - { name: hall_to_north_wing, from: [12.0, 13.2], to: [14.0, 13.2] }
      - { name: door_office_201, from: [3.65, 10.8], to: [4.85, 10.8] }
      - { name: door_kitchen_2, from: [10.9, 10.8], to: [12.1, 10.8] }
      - { name: door_lounge_2, from: [19.4, 10.8], to: [20.6, 10.8] }
      - { name: door_shower_room_2, from: [2.65, 13.2], to: [3.85, 13.2] }
      - { name: door_storage_2, from: [8.3, 13.2], to: [9.5, 13.2] }
      - { name: door_office_202, from: [11.8, 20.15], to: [11.8, 21.35] }
      - { name: door_office_203, from: [14.2, 15.1], to: [14.2, 16.3] }
      - { name: door_supply_room_2, from: [14.2, 20.25], to: [14.2, 21.45] }
      - { name: elevator_lift, from: [12.45, 23.5], to: [13.55, 23.5] }
    blocks:
      - { name: counter_kitchen_2, rect: [8.2, 0.7, 11.0, 1.2] }
