# yaml-language-server: $schema=../../schemas/building.schema.json
name: b1
description: "Three-floor office building: one east-west corridor per floor, reception, lounge and shower room on the ground floor, kitchen on every floor, art studio on floor 3"
floors:
  - id: 1
    name: Ground floor
    description: "The entrance level, with the reception"
    map: maps/floor1.yaml
    rooms:
      - { name: reception, description: "front desk" }
      - { name: lounge, description: "sofa and coffee table" }
      - { name: shower room, description: "shelf of towels and toiletries, and a bench" }
      - { name: storage, description: "tall shelves" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: office, description: "desks" }
  - id: 2
    name: Second floor
    description: "Meeting rooms and offices"
    map: maps/floor2.yaml
    rooms:
      - { name: break room, description: "sofa and coffee table" }
      - { name: office, description: "desks" }
      - { name: conference room, description: "meeting table" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: lounge, description: "sofa and coffee table" }
      - { name: storage, description: "tall shelves" }
  - id: 3
    name: Third floor
    description: "Offices, the art studio and the print room"
    map: maps/floor3.yaml
    rooms:
      - { name: art studio, description: "work desk" }
      - { name: office, description: "desks" }
      - { name: print room, description: "desk by the printers" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: lounge, description: "sofa and coffee table" }
      - { name: storage, description: "tall shelves" }
landmarks:
  - { id: corridor_w_1, floor: 1, pose: [7.5, 8.2, 0.0], image: landmarks/corridor_w_1.png, room: corridor }
  - { id: corridor_m_1, floor: 1, pose: [15.0, 8.2, 0.0], image: landmarks/corridor_m_1.png, room: corridor }
  - { id: corridor_e_1, floor: 1, pose: [23.0, 8.2, 0.0], image: landmarks/corridor_e_1.png, room: corridor }
  - { id: reception_1, floor: 1, pose: [5.5, 5.4, -1.571], image: landmarks/reception_1.png, room: reception }
  - { id: lounge_1, floor: 1, pose: [13.5, 5.4, -1.571], image: landmarks/lounge_1.png, room: lounge }
  - { id: shower_room_1, floor: 1, pose: [19.5, 5.4, -1.571], image: landmarks/shower_room_1.png, room: shower room }
  - { id: storage_1, floor: 1, pose: [25.75, 5.4, -1.571], image: landmarks/storage_1.png, room: storage }
  - { id: kitchen_1, floor: 1, pose: [9.6, 10.2, 1.372], image: landmarks/kitchen_1.png, room: kitchen }
  - { id: office_101, floor: 1, pose: [17.0, 11.0, 2.171], image: landmarks/office_101.png, room: office }
  - { id: office_102, floor: 1, pose: [25.25, 11.0, 0.971], image: landmarks/office_102.png, room: office }
  - { id: elevator_1, floor: 1, pose: [2.9, 8.2, 1.371], image: landmarks/elevator_1.png, room: elevator lobby, elevator: main }
  - { id: corridor_w_2, floor: 2, pose: [7.5, 8.2, 0.0], image: landmarks/corridor_w_2.png, room: corridor }
  - { id: corridor_m_2, floor: 2, pose: [15.0, 8.2, 0.0], image: landmarks/corridor_m_2.png, room: corridor }
  - { id: corridor_e_2, floor: 2, pose: [23.0, 8.2, 0.0], image: landmarks/corridor_e_2.png, room: corridor }
  - { id: break_room_2, floor: 2, pose: [4.25, 5.4, -1.571], image: landmarks/break_room_2.png, room: break room }
  - { id: office_201, floor: 2, pose: [11.5, 5.4, -0.971], image: landmarks/office_201.png, room: office }
  - { id: office_202, floor: 2, pose: [18.5, 5.4, -2.171], image: landmarks/office_202.png, room: office }
  - { id: conference_room_2, floor: 2, pose: [25.75, 5.4, -1.571], image: landmarks/conference_room_2.png, room: conference room }
  - { id: kitchen_2, floor: 2, pose: [10.1, 10.2, 1.372], image: landmarks/kitchen_2.png, room: kitchen }
  - { id: lounge_2, floor: 2, pose: [18.0, 11.0, 1.571], image: landmarks/lounge_2.png, room: lounge }
  - { id: storage_2, floor: 2, pose: [25.75, 11.0, 1.571], image: landmarks/storage_2.png, room: storage }
  - { id: elevator_2, floor: 2, pose: [2.9, 8.2, 1.371], image: landmarks/elevator_2.png, room: elevator lobby, elevator: main }
  - { id: corridor_w_3, floor: 3, pose: [7.5, 8.2, 0.0], image: landmarks/corridor_w_3.png, room: corridor }
  - { id: corridor_m_3, floor: 3, pose: [15.0, 8.2, 0.0], image: landmarks/corridor_m_3.png, room: corridor }
  - { id: corridor_e_3, floor: 3, pose: [23.0, 8.2, 0.0], image: landmarks/corridor_e_3.png, room: corridor }
  - { id: art_studio_3, floor: 3, pose: [5.0, 5.4, -0.971], image: landmarks/art_studio_3.png, room: art studio }
  - { id: office_301, floor: 3, pose: [12.5, 5.4, -1.571], image: landmarks/office_301.png, room: office }
  - { id: office_302, floor: 3, pose: [19.5, 5.4, -2.171], image: landmarks/office_302.png, room: office }
  - { id: print_room_3, floor: 3, pose: [26.25, 5.4, -1.571], image: landmarks/print_room_3.png, room: print room }
  - { id: kitchen_3, floor: 3, pose: [9.6, 10.2, 1.372], image: landmarks/kitchen_3.png, room: kitchen }
  - { id: lounge_3, floor: 3, pose: [17.0, 11.0, 1.571], image: landmarks/lounge_3.png, room: lounge }
  - { id: storage_3, floor: 3, pose: [25.25, 11.0, 1.571], image: landmarks/storage_3.png, room: storage }
  - { id: elevator_3, floor: 3, pose: [2.9, 8.2, 1.371], image: landmarks/elevator_3.png, room: elevator lobby, elevator: main }
edges:
  - { from: corridor_w_1, to: corridor_m_1 }
  - { from: corridor_m_1, to: corridor_e_1 }
  - { from: corridor_w_1, to: reception_1 }
  - { from: corridor_m_1, to: lounge_1, door: door_lounge_1 }
  - { from: corridor_e_1, to: shower_room_1, door: door_shower_room_1 }
  - { from: corridor_e_1, to: storage_1, door: door_storage_1 }
  - { from: corridor_w_1, to: kitchen_1, door: door_kitchen_1 }
  - { from: corridor_m_1, to: office_101, door: door_office_101 }
  - { from: corridor_e_1, to: office_102, door: door_office_102 }
  - { from: corridor_w_1, to: elevator_1 }
  - { from: corridor_w_2, to: corridor_m_2 }
  - { from: corridor_m_2, to: corridor_e_2 }
  - { from: corridor_w_2, to: break_room_2, door: door_break_room_2 }
  - { from: corridor_m_2, to: office_201, door: door_office_201 }
  - { from: corridor_m_2, to: office_202, door: door_office_202 }
  - { from: corridor_e_2, to: conference_room_2, door: door_conference_room_2 }
  - { from: corridor_w_2, to: kitchen_2, door: door_kitchen_2 }
  - { from: corridor_m_2, to: lounge_2, door: door_lounge_2 }
  - { from: corridor_e_2, to: storage_2, door: door_storage_2 }
  - { from: corridor_w_2, to: elevator_2 }
  - { from: corridor_w_3, to: corridor_m_3 }
  - { from: corridor_m_3, to: corridor_e_3 }
  - { from: corridor_w_3, to: art_studio_3, door: door_art_studio_3 }
  - { from: corridor_m_3, to: office_301, door: door_office_301 }
  - { from: corridor_e_3, to: office_302, door: door_office_302 }
  - { from: corridor_e_3, to: print_room_3, door: door_print_room_3 }
  - { from: corridor_w_3, to: kitchen_3, door: door_kitchen_3 }
  - { from: corridor_m_3, to: lounge_3, door: door_lounge_3 }
  - { from: corridor_e_3, to: storage_3, door: door_storage_3 }
  - { from: corridor_w_3, to: elevator_3 }
  - { from: elevator_1, to: elevator_2, via: main }
  - { from: elevator_2, to: elevator_3, via: main }
elevators:
  - id: main
    stops:
      - { floor: 1, cab: [2.9, 10.3, -1.571], door: [2.9, 9.4] }
      - { floor: 2, cab: [2.9, 10.3, -1.571], door: [2.9, 9.4] }
      - { floor: 3, cab: [2.9, 10.3, -1.571], door: [2.9, 9.4] }
