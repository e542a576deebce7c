name: room_a
description: >
  A 7 x 8 m lab like the paper's first room: spacious and uncluttered, with a
  table and chairs, boxes and a column. The robot stands at the middle of the
  south wall facing into the room; one wheelchair drives a compound route with
  stops and turns (the paper's Fig. 3a) and a person walks across.
duration: 30.0
scanner: lms200
sensor: {pose: [0.0, 0.0, 0.0]}
walls:
  - points: [[-0.6, -4.0], [6.5, -4.0], [6.5, 4.0], [-0.6, 4.0], [-0.6, -4.0]]
    doorways: [{edge: 2, at: 5.0, width: 0.9}]
objects:
  - {cls: table, id: 1, pose: [5.2, 2.6, 0.0], params: {length: 1.4, width: 0.8}}
  - {cls: chair, id: 2, pose: [4.2, 2.6, 0.0]}
  - {cls: chair, id: 3, pose: [5.2, 1.8, 1.57]}
  - {cls: box, id: 4, pose: [5.9, -3.4, 0.2], params: {length: 0.6, width: 0.5}}
  - {cls: box, id: 5, pose: [5.1, -3.5, 0.0], params: {length: 0.4, width: 0.4}}
  - {cls: column, id: 6, pose: [3.2, -3.7, 0.0], params: {radius: 0.25, square: true}}
  - {cls: bin, id: 7, pose: [0.4, 3.6, 0.0]}
  - cls: wheelchair
    id: 10
    waypoints: [[3.5, -2.5], [3.5, 0.5], [1.8, 1.5], [2.8, 2.8]]
    speed: 0.6
    pause: 2.0
    start: 1.0
  - {cls: person, id: 11, waypoints: [[1.5, 3.5], [1.5, -3.5]], speed: 1.1, start: 8.0}
# The paper's fourteen wheelchair locations: 1.2-4.4 m from the sensor, some near walls or props.
positions:
  - [1.2, 0.0]
  - [1.8, -0.9]
  - [2.0, 1.1]
  - [2.6, 0.0]
  - [2.8, -1.9]
  - [2.5, 2.4]
  - [3.4, 0.8]
  - [3.3, -0.9]
  - [3.0, 3.2]
  - [1.2, -2.6]
  - [1.0, 2.8]
  - [3.8, 1.7]
  - [3.6, -2.6]
  - [1.5, 1.2]
