# yaml-language-server: $schema=../schema/scene.schema.json
# The fountain in a gusting wind: the jet leans downwind and sways as gusts come and go;
# drag keeps the drops from flying off (terminal speed in the wind's direction is F / k).
seed: 41
timestep_ms: 10
duration: 10
camera: {eye: [2, 2, 11], target: [2, 1, 0], fov: 50}
entities:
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
      age: [1.5, 4]
      mass: 0.01
    forces:
      - constant: [0, -0.098, 0]
      - drag: 0.002
      - wind: {direction: [1, 0, 0], strength: 0.02, gust: {amplitude: 0.015, period: 1.2}}
