# yaml-language-server: $schema=../schema/scene.schema.json
# The fountain in a gusting wind: the jet leans downwind and sways as gusts come and go;
# drag keeps the drops from flying off (terminal speed in the wind's direction is F / k).
seed: 41
timestep_ms: 10
duration: 10
camera: {eye: [0.5, 1.4, 5], target: [0.5, 0.7, 0], fov: 50}
entities:
  - name: nozzle                # where the jet starts, so the drift downwind reads
    mesh: {primitive: cylinder, radius: 0.12, height: 0.3}
    transform: {translation: [0, 0.15, 0]}
    material: {color: [0.55, 0.55, 0.6]}
  - name: floor
    mesh: {primitive: box, size: [8, 0.04, 4]}
    transform: {translation: [2, -0.02, 0]}
    material: {color: [0.4, 0.42, 0.45]}
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.2, friction: 0.4}
  - name: fountain
    emitter:
      count: 15000
      shape: box
      size: [0.05, 0, 0.05]
      velocity: [0, 5.5, 0]
      speed: [0, 0.8]
      color: [0.3, 0.6, 1.0]
      color_variation: [0.2, 0.2, 0]
      age: [1.5, 2.5]            # lives about 1.6 s: the drops fly about 1.1 s, then land and splash
      prewarm: 2                 # seconds simulated before t = 0: a steady jet from the first frame
      mass: 0.01
    forces:
      - constant: [0, -0.098, 0]
      - drag: 0.002
      - wind: {direction: [1, 0, 0], strength: 0.02, gust: {amplitude: 0.015, period: 1.2}}
    particle_style: {shape: streaks, streak: 0.06}   # each drop a short line along its velocity: the wind bends them
