# yaml-language-server: $schema=../schema/scene.schema.json
# A moving collider: a ball swings back and forth through a falling curtain of sand and bats
# it away. A collider bounces particles relative to its own motion, so grains leave the ball
# faster than it moves (it peaks at 7.5 m/s mid-swing, the fastest grains reach about 11), and
# the path test is made as the ball sees it, so even at full speed no grain slips through it.
seed: 41
timestep_ms: 10
duration: 4
camera: {eye: [0, 2.2, 7.5], target: [0, 1.8, 0], fov: 55}
entities:
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.2, friction: 0.6}
  - name: bat
    transform: {translation: [-2.5, 1.2, 0]}
    variation:
      translation:   # ease across and back: 5 m in 1 s each way, up to about 7.5 m/s
        times: [0, 1, 2, 3, 4]
        points: [[-2.5, 1.2, 0], [-2.5, 1.2, 0], [2.5, 1.2, 0], [2.5, 1.2, 0],
                 [2.5, 1.2, 0], [2.5, 1.2, 0], [-2.5, 1.2, 0], [-2.5, 1.2, 0],
                 [-2.5, 1.2, 0], [-2.5, 1.2, 0], [2.5, 1.2, 0], [2.5, 1.2, 0],
                 [2.5, 1.2, 0], [2.5, 1.2, 0], [-2.5, 1.2, 0], [-2.5, 1.2, 0]]
    mesh: {primitive: sphere, radius: 0.5}
    material: {color: [0.85, 0.35, 0.15]}
    collider: {sphere: {radius: 0.5}, restitution: 0.3, friction: 0.1}
  - name: hopper   # a tall box: the pool is full from time 0, so the curtain is too
    transform: {translation: [0, 4, 0]}
    emitter:
      count: 20000
      shape: box
      size: [0.5, 4, 0.5]
      velocity: [0, -1, 0]
      speed: [0, 0.2]
      color: [0.85, 0.75, 0.45]
      color_variation: [0.1, 0.1, 0.1]
      age: [0.9, 1.8]
      mass: 0.001
    forces:
      - constant: [0, -0.0098, 0]    # gravity on 1 g
