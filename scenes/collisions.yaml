# yaml-language-server: $schema=../schema/scene.schema.json
# A fountain sprays upwards onto a ball hanging above it; drops bounce off the ball and land
# on a ground plane, where they skid (friction) and settle (restitution 0.3). The ball bobs
# up and down on a keyframed path: colliders move with their entity's transform.
seed: 11
timestep_ms: 10
duration: 8
camera: {eye: [0, 3, 9], target: [0, 1.2, 0], fov: 50}
entities:
  - name: floor             # a floor to stand on, so contact and shadows read
    transform: {translation: [0, -0.01, 0]}   # just below the grid, so the two do not z-fight
    mesh: {primitive: plane, size: [8, 8]}
    material: {color: [0.3, 0.31, 0.34], shininess: 0}
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.3, friction: 0.2}
  - name: ball
    transform: {translation: [0, 2.5, 0]}
    variation:
      translation:
        times: [0, 4, 8]
        points: [[0, 2.5, 0], [0, 2.2, 0], [0, 2.0, 0], [0, 2.0, 0],
                 [0, 2.0, 0], [0, 2.0, 0], [0, 2.2, 0], [0, 2.5, 0]]
    mesh: {primitive: sphere, radius: 0.6}
    material: {color: [0.8, 0.3, 0.2]}
    collider: {sphere: {center: [0, 0, 0], radius: 0.6}, restitution: 0.6, friction: 0.05}
  - name: fountain
    transform: {translation: [0, 0.05, 0]}
    emitter:
      count: 20000
      shape: box
      size: [0.1, 0, 0.1]
      velocity: [0, 6.5, 0]
      speed: [0, 1.2]
      color: [0.2, 0.5, 0.9]
      color_variation: [0.2, 0.3, 0.1]
      age: [2, 5]                    # lives about 2.2 s: up, off the ball, down and a skid
      mass: 0.01
      prewarm: 3                     # seconds simulated before t = 0: a steady jet from the first frame
    forces:
      - constant: [0, -0.098, 0]     # gravity on 10 g
      - drag: 0.0005
