# yaml-language-server: $schema=../schema/scene.schema.json
# Rain: drops born in a wide box above the scene, falling fast and slightly slanted by the
# wind, drawn as streaks (a line back along the velocity, the length of 25 ms of travel).
# They splash off the ground with little bounce and soon die. The emitter is prewarmed for
# a drop's life, so rain falls steadily from the first frame instead of in sheets.
seed: 31
timestep_ms: 10
duration: 10
camera: {eye: [0, 2, 10], target: [0, 1.5, 0], fov: 55}
entities:
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.15, friction: 0.5}
  - name: clouds
    transform: {translation: [0, 7, -1]}
    emitter:
      count: 25000
      shape: box
      size: [32, 1, 14]            # wider than the view: its sides never show as walls
      velocity: [0, -8, 0]
      speed: [0, 0.5]
      color: [0.6, 0.7, 0.85]
      color_variation: [0.1, 0.1, 0.1]
      age: [0.9, 1.3]
      mass: 0.00005
      prewarm: 1.5                                 # seconds simulated before t = 0
    forces:
      - constant: [0, -0.00049, 0]                 # gravity on 0.05 g
      - drag: 0.00005                              # terminal speed about 10 m/s
      - wind: {direction: [1, 0, 0], strength: 0.0001, gust: {amplitude: 0.00005, period: 1}}
    particle_style: {shape: streaks, streak: 0.025}
