# yaml-language-server: $schema=../schema/scene.schema.json
# Snow: flakes born anywhere in a tall box above the ground, falling slowly. Drag makes them
# drift at terminal speed (weight / k = 1 m/s), a gentle gusting wind pushes them sideways,
# and they stop where they land (ground restitution 0, friction 1) and lie there until they
# melt. The emitter is prewarmed for one flake's life, so snow falls steadily from the first
# frame (without it, all flakes are born at t = 0 and would melt together at t = 6).
seed: 21
timestep_ms: 10
duration: 20
camera: {eye: [0, 2.5, 12], target: [0, 2.5, 0], fov: 55}
entities:
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0, friction: 1}
  - name: sky
    transform: {translation: [0, 4.5, 0]}
    emitter:
      count: 45000
      shape: box
      size: [28, 8, 14]            # wider and taller than the view: its edges never show as walls
      velocity: [0, -1, 0]
      speed: [0, 0.15]
      color: [0.9, 0.92, 1.0]
      color_variation: [0.1, 0.08, 0]
      age: [6, 8]
      mass: 0.001
      prewarm: 6.5                                 # seconds simulated before t = 0
    forces:
      - constant: [0, -0.0098, 0]                  # gravity on 1 g
      - drag: 0.0098                               # terminal speed 1 m/s
      - wind: {direction: [1, 0, 0.3], strength: 0.003, gust: {amplitude: 0.004, period: 2.5}}
    particle_style: {shape: spheres, size: 0.05}
