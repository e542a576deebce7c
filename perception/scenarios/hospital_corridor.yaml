name: hospital_corridor
description: >
  A 3 m wide, 30 m long hospital corridor with doorways on both sides, beds
  and a chair parked along the walls, bins and a walker. The robot drives
  slowly east along the right lane and stops; wheelchairs come towards it,
  overtake, stop and turn into a doorway; people walk in both directions.
duration: 60.0
scanner: lms200
sensor: {waypoints: [[0.0, -0.7], [10.0, -0.7]], speed: 0.25, pause: 5.0}
walls:
  - points: [[-3.0, -1.5], [28.0, -1.5]]
    doorways: [{edge: 0, at: 9.0, width: 1.2}, {edge: 0, at: 19.0, width: 1.2}]
  - points: [[-3.0, 1.5], [28.0, 1.5]]
    doorways: [{edge: 0, at: 7.0, width: 1.2}, {edge: 0, at: 17.0, width: 1.2}]
  - points: [[9.4, -1.5], [9.4, -3.5], [12.0, -3.5]]
objects:
  - {cls: bed, id: 1, pose: [14.0, 1.0, 0.0]}
  - {cls: bed, id: 2, pose: [22.0, -1.0, 0.0]}
  - {cls: chair, id: 3, pose: [11.5, 1.2, -1.57]}
  - {cls: bin, id: 4, pose: [6.0, -1.3, 0.0]}
  - {cls: bin, id: 5, pose: [18.0, 1.3, 0.0]}
  - {cls: box, id: 6, pose: [26.0, 0.9, 0.0], params: {length: 0.6, width: 0.6}}
  - {cls: column, id: 7, pose: [12.5, -1.3, 0.0], params: {radius: 0.2, square: true}}
  - {cls: powered_wheelchair, id: 8, pose: [20.0, 1.0, 3.14]}
  - cls: wheelchair
    id: 20
    waypoints: [[20.0, 0.6], [5.0, 0.6], [3.0, 0.6], [3.0, 0.0], [-2.0, 0.3]]
    speed: 0.7
    pause: 1.5
  - cls: wheelchair
    id: 21
    waypoints: [[13.0, 0.6], [17.0, 0.6], [17.0, 2.5]]
    speed: 0.5
    pause: 3.0
    start: 4.0
  - cls: wheelchair
    id: 22
    waypoints: [[8.0, -0.2], [12.0, -0.2], [16.0, 0.2], [25.0, 0.2]]
    speed: 0.6
    pause: 2.0
    start: 2.0
  - {cls: wheelchair, id: 23, pose: [24.0, -0.9, 1.2]}
  - {cls: person, id: 30, waypoints: [[25.0, -0.2], [1.0, -0.2]], speed: 1.2, start: 10.0}
  - {cls: person, id: 31, waypoints: [[2.0, 0.9], [26.0, 0.9]], speed: 1.0, start: 1.0}
  - {cls: person, id: 32, waypoints: [[15.0, 1.2], [15.0, -0.8], [18.0, -0.8]], speed: 0.9, pause: 4.0}
  - {cls: walker, id: 33, waypoints: [[23.0, 0.5], [14.0, 0.5]], speed: 0.4, start: 5.0}
