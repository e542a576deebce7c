name: room_b
description: >
  A 10 x 5.5 m hall like the paper's second room: a long space with a row of
  chairs along one wall, boxes, bins and two round columns. The robot stands
  near the west wall facing east.
duration: 30.0
scanner: lms200
sensor: {pose: [0.0, 0.0, 0.0]}
walls:
  - points: [[-0.5, -2.5], [9.5, -2.5], [9.5, 3.0], [-0.5, 3.0], [-0.5, -2.5]]
    doorways: [{edge: 0, at: 7.0, width: 1.2}, {edge: 2, at: 3.0, width: 0.9}]
objects:
  - {cls: chair, id: 1, pose: [2.5, 2.6, -1.57]}
  - {cls: chair, id: 2, pose: [3.1, 2.6, -1.57]}
  - {cls: chair, id: 3, pose: [3.7, 2.6, -1.57]}
  - {cls: chair, id: 4, pose: [4.3, 2.6, -1.57]}
  - {cls: column, id: 5, pose: [5.0, -1.0, 0.0], params: {radius: 0.2}}
  - {cls: column, id: 6, pose: [5.0, 1.5, 0.0], params: {radius: 0.2}}
  - {cls: box, id: 7, pose: [7.5, 2.5, 0.0], params: {length: 0.8, width: 0.6}}
  - {cls: box, id: 8, pose: [1.5, -2.2, 0.3], params: {length: 0.5, width: 0.4}}
  - {cls: bin, id: 9, pose: [0.0, 2.6, 0.0], params: {radius: 0.15}}
  - {cls: bin, id: 12, pose: [8.8, -2.1, 0.0]}
  - {cls: table, id: 13, pose: [6.8, 0.2, 1.57], params: {length: 1.2, width: 0.6}}
  - cls: wheelchair
    id: 10
    waypoints: [[4.0, -1.8], [2.0, -0.5], [2.0, 1.0], [3.5, 1.8]]
    speed: 0.5
    pause: 1.5
  - {cls: person, id: 11, waypoints: [[6.0, -2.0], [6.0, 2.5]], speed: 1.0, loop: true}
positions:
  - [1.0, 0.5]
  - [1.6, -1.2]
  - [1.8, 1.6]
  - [2.4, 0.2]
  - [2.9, -1.6]
  - [3.0, 1.2]
  - [3.5, -0.6]
  - [3.9, 0.6]
  - [3.2, 2.0]
  - [2.2, -2.0]
  - [1.2, 2.3]
  - [3.8, -1.6]
  - [3.7, 1.9]
  - [1.3, -0.4]
