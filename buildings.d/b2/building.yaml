# yaml-language-server: $schema=../../schemas/building.schema.json
name: b2
description: "Two-floor lab building: an east-west hall with a north wing, reception and cafe kitchen downstairs, shower room upstairs"
floors:
  - id: 1
    name: Lobby level
    description: "The entrance level, with the reception and the cafe kitchen"
    map: maps/floor1.yaml
    rooms:
      - { name: reception, description: "front desk" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: lounge, description: "sofa and coffee table" }
      - { name: storage, description: "tall shelves" }
      - { name: copy room, description: "desk by the copiers" }
      - { name: office, description: "desks" }
      - { name: mail room, description: "shelf of mail" }
  - id: 2
    name: Upper level
    description: "Offices and the shower room"
    map: maps/floor2.yaml
    rooms:
      - { name: office, description: "desks" }
      - { name: kitchen, description: "counter and dining table" }
      - { name: lounge, description: "sofa and coffee table" }
      - { name: shower room, description: "shelf of towels and toiletries, and a bench" }
      - { name: storage, description: "tall shelves" }
      - { name: supply room, description: "shelf of supplies" }
landmarks:
  - { id: hall_w_1, floor: 1, pose: [5.0, 12.0, 0.0], image: landmarks/hall_w_1.png, room: corridor }
  - { id: hall_c_1, floor: 1, pose: [13.0, 12.0, 0.0], image: landmarks/hall_c_1.png, room: corridor }
  - { id: hall_e_1, floor: 1, pose: [21.0, 12.0, 0.0], image: landmarks/hall_e_1.png, room: corridor }
  - { id: wing_1, floor: 1, pose: [13.0, 18.0, 1.571], image: landmarks/wing_1.png, room: corridor }
  - { id: reception_1, floor: 1, pose: [4.25, 9.2, -1.571], image: landmarks/reception_1.png, room: reception }
  - { id: kitchen_1, floor: 1, pose: [11.5, 9.2, -1.571], image: landmarks/kitchen_1.png, room: kitchen }
  - { id: lounge_1, floor: 1, pose: [20.0, 9.2, -1.571], image: landmarks/lounge_1.png, room: lounge }
  - { id: storage_1, floor: 1, pose: [3.25, 14.8, 1.571], image: landmarks/storage_1.png, room: storage }
  - { id: copy_room_1, floor: 1, pose: [8.9, 14.8, 1.571], image: landmarks/copy_room_1.png, room: copy room }
  - { id: office_101, floor: 1, pose: [5.1, 20.75, 3.142], image: landmarks/office_101.png, room: office }
  - { id: office_102, floor: 1, pose: [20.9, 15.7, 0.0], image: landmarks/office_102.png, room: office }
  - { id: mail_room_1, floor: 1, pose: [15.8, 20.85, 0.0], image: landmarks/mail_room_1.png, room: mail room }
  - { id: elevator_1, floor: 1, pose: [13.0, 22.3, 1.371], image: landmarks/elevator_1.png, room: elevator lobby, elevator: lift }
  - { id: hall_w_2, floor: 2, pose: [5.0, 12.0, 0.0], image: landmarks/hall_w_2.png, room: corridor }
  - { id: hall_c_2, floor: 2, pose: [13.0, 12.0, 0.0], image: landmarks/hall_c_2.png, room: corridor }
  - { id: hall_e_2, floor: 2, pose: [21.0, 12.0, 0.0], image: landmarks/hall_e_2.png, room: corridor }
  - { id: wing_2, floor: 2, pose: [13.0, 18.0, 1.571], image: landmarks/wing_2.png, room: corridor }
  - { id: office_201, floor: 2, pose: [4.25, 5.1, -1.571], image: landmarks/office_201.png, room: office }
  - { id: kitchen_2, floor: 2, pose: [11.5, 9.2, -1.571], image: landmarks/kitchen_2.png, room: kitchen }
  - { id: lounge_2, floor: 2, pose: [20.0, 9.2, -1.571], image: landmarks/lounge_2.png, room: lounge }
  - { id: shower_room_2, floor: 2, pose: [3.25, 14.8, 1.571], image: landmarks/shower_room_2.png, room: shower room }
  - { id: storage_2, floor: 2, pose: [8.9, 14.8, 1.571], image: landmarks/storage_2.png, room: storage }
  - { id: office_202, floor: 2, pose: [5.1, 20.75, 3.142], image: landmarks/office_202.png, room: office }
  - { id: office_203, floor: 2, pose: [20.9, 15.7, 0.0], image: landmarks/office_203.png, room: office }
  - { id: supply_room_2, floor: 2, pose: [15.8, 20.85, 0.0], image: landmarks/supply_room_2.png, room: supply room }
  - { id: elevator_2, floor: 2, pose: [13.0, 22.3, 1.371], image: landmarks/elevator_2.png, room: elevator lobby, elevator: lift }
edges:
  - { from: hall_w_1, to: hall_c_1 }
  - { from: hall_c_1, to: hall_e_1 }
  - { from: hall_c_1, to: wing_1 }
  - { from: hall_w_1, to: reception_1 }
  - { from: hall_c_1, to: kitchen_1, door: door_kitchen_1 }
  - { from: hall_e_1, to: lounge_1, door: door_lounge_1 }
  - { from: hall_w_1, to: storage_1, door: door_storage_1 }
  - { from: hall_w_1, to: copy_room_1, door: door_copy_room_1 }
  - { from: wing_1, to: office_101, door: door_office_101 }
  - { from: wing_1, to: office_102, door: door_office_102 }
  - { from: wing_1, to: mail_room_1, door: door_mail_room_1 }
  - { from: wing_1, to: elevator_1 }
  - { from: hall_w_2, to: hall_c_2 }
  - { from: hall_c_2, to: hall_e_2 }
  - { from: hall_c_2, to: wing_2 }
  - { from: hall_w_2, to: office_201, door: door_office_201 }
  - { from: hall_c_2, to: kitchen_2, door: door_kitchen_2 }
  - { from: hall_e_2, to: lounge_2, door: door_lounge_2 }
  - { from: hall_w_2, to: shower_room_2, door: door_shower_room_2 }
  - { from: hall_w_2, to: storage_2, door: door_storage_2 }
  - { from: wing_2, to: office_202, door: door_office_202 }
  - { from: wing_2, to: office_203, door: door_office_203 }
  - { from: wing_2, to: supply_room_2, door: door_supply_room_2 }
  - { from: wing_2, to: elevator_2 }
  - { from: elevator_1, to: elevator_2, via: lift }
elevators:
  - id: lift
    stops:
      - { floor: 1, cab: [13.0, 24.4, -1.571], door: [13.0, 23.5] }
      - { floor: 2, cab: [13.0, 24.4, -1.571], door: [13.0, 23.5] }
