# yaml-language-server: $schema=../../schemas/building.schema.json
name: b3
description: "Two-floor teaching building: one north-south corridor, a main elevator at the south end and a freight elevator at the north end"
floors:
  - id: 1
    name: Ground floor
    description: "The entrance level, with the reception and the workshop"
    map: maps/floor1.yaml
    rooms:
      - { name: reception, description: "front desk" }
      - { name: lounge, description: "sofa and coffee table" }
      - { name: office, description: "desks" }
      - { name: workshop, description: "shelves of tools" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: storage, description: "tall shelves" }
  - id: 2
    name: First floor
    description: "Offices, the lab and the archive"
    map: maps/floor2.yaml
    rooms:
      - { name: break room, description: "sofa and coffee table" }
      - { name: office, description: "desks" }
      - { name: archive, description: "shelves of files" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: lab, description: "lab desk" }
landmarks:
  - { id: corridor_s_1, floor: 1, pose: [12.0, 5.0, 1.571], image: landmarks/corridor_s_1.png, room: corridor }
  - { id: corridor_m_1, floor: 1, pose: [12.0, 14.5, -1.571], image: landmarks/corridor_m_1.png, room: corridor }
  - { id: corridor_n_1, floor: 1, pose: [12.0, 23.5, 1.571], image: landmarks/corridor_n_1.png, room: corridor }
  - { id: reception_1, floor: 1, pose: [9.2, 4.25, 3.142], image: landmarks/reception_1.png, room: reception }
  - { id: lounge_1, floor: 1, pose: [9.2, 12.0, 3.142], image: landmarks/lounge_1.png, room: lounge }
  - { id: office_101, floor: 1, pose: [5.1, 20.6, 3.142], image: landmarks/office_101.png, room: office }
  - { id: workshop_1, floor: 1, pose: [9.2, 28.25, 3.142], image: landmarks/workshop_1.png, room: workshop }
  - { id: kitchen_1, floor: 1, pose: [14.8, 6.0, 0.0], image: landmarks/kitchen_1.png, room: kitchen }
  - { id: storage_1, floor: 1, pose: [14.8, 13.5, 0.0], image: landmarks/storage_1.png, room: storage }
  - { id: office_102, floor: 1, pose: [18.9, 23.0, 0.0], image: landmarks/office_102.png, room: office }
  - { id: elevator_main_1, floor: 1, pose: [12.0, 1.4, 0.2], image: landmarks/elevator_main_1.png, room: elevator lobby, elevator: main }
  - { id: elevator_freight_1, floor: 1, pose: [12.0, 26.1, 2.942], image: landmarks/elevator_freight_1.png, room: elevator lobby, elevator: freight }
  - { id: corridor_s_2, floor: 2, pose: [12.0, 5.0, 1.571], image: landmarks/corridor_s_2.png, room: corridor }
  - { id: corridor_m_2, floor: 2, pose: [12.0, 14.5, -1.571], image: landmarks/corridor_m_2.png, room: corridor }
  - { id: corridor_n_2, floor: 2, pose: [12.0, 23.5, 1.571], image: landmarks/corridor_n_2.png, room: corridor }
  - { id: break_room_2, floor: 2, pose: [9.2, 4.25, 3.142], image: landmarks/break_room_2.png, room: break room }
  - { id: office_201, floor: 2, pose: [5.1, 12.0, 3.142], image: landmarks/office_201.png, room: office }
  - { id: office_202, floor: 2, pose: [5.1, 20.6, 2.571], image: landmarks/office_202.png, room: office }
  - { id: archive_2, floor: 2, pose: [9.2, 28.25, 3.142], image: landmarks/archive_2.png, room: archive }
  - { id: kitchen_2, floor: 2, pose: [14.8, 6.0, 0.0], image: landmarks/kitchen_2.png, room: kitchen }
  - { id: lab_2, floor: 2, pose: [18.9, 13.5, 0.0], image: landmarks/lab_2.png, room: lab }
  - { id: office_203, floor: 2, pose: [18.9, 23.0, 0.6], image: landmarks/office_203.png, room: office }
  - { id: elevator_main_2, floor: 2, pose: [12.0, 1.4, 0.2], image: landmarks/elevator_main_2.png, room: elevator lobby, elevator: main }
  - { id: elevator_freight_2, floor: 2, pose: [12.0, 26.1, 2.942], image: landmarks/elevator_freight_2.png, room: elevator lobby, elevator: freight }
edges:
  - { from: corridor_s_1, to: corridor_m_1 }
  - { from: corridor_m_1, to: corridor_n_1 }
  - { from: corridor_s_1, to: reception_1 }
  - { from: corridor_m_1, to: lounge_1, door: door_lounge_1 }
  - { from: corridor_n_1, to: office_101, door: door_office_101 }
  - { from: corridor_n_1, to: workshop_1, door: door_workshop_1 }
  - { from: corridor_s_1, to: kitchen_1, door: door_kitchen_1 }
  - { from: corridor_m_1, to: storage_1, door: door_storage_1 }
  - { from: corridor_n_1, to: office_102, door: door_office_102 }
  - { from: corridor_s_1, to: elevator_main_1 }
  - { from: corridor_n_1, to: elevator_freight_1 }
  - { from: corridor_s_2, to: corridor_m_2 }
  - { from: corridor_m_2, to: corridor_n_2 }
  - { from: corridor_s_2, to: break_room_2, door: door_break_room_2 }
  - { from: corridor_m_2, to: office_201, door: door_office_201 }
  - { from: corridor_n_2, to: office_202, door: door_office_202 }
  - { from: corridor_n_2, to: archive_2, door: door_archive_2 }
  - { from: corridor_s_2, to: kitchen_2, door: door_kitchen_2 }
  - { from: corridor_m_2, to: lab_2, door: door_lab_2 }
  - { from: corridor_n_2, to: office_203, door: door_office_203 }
  - { from: corridor_s_2, to: elevator_main_2 }
  - { from: corridor_n_2, to: elevator_freight_2 }
  - { from: elevator_main_1, to: elevator_main_2, via: main }
  - { from: elevator_freight_1, to: elevator_freight_2, via: freight }
elevators:
  - id: main
    stops:
      - { floor: 1, cab: [14.1, 1.4, 3.142], door: [13.2, 1.4] }
      - { floor: 2, cab: [14.1, 1.4, 3.142], door: [13.2, 1.4] }
  - id: freight
    stops:
      - { floor: 1, cab: [9.9, 26.1, 0.0], door: [10.8, 26.1] }
      - { floor: 2, cab: [9.9, 26.1, 0.0], door: [10.8, 26.1] }
