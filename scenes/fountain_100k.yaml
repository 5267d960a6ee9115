# A large fountain: 200k particles from an emitter that circles the origin, so the stream of
# newborns leaves a spiral trail; gravity 10 m/s^2 down. Render it as points.
seed: 3
timestep_ms: 10
duration: 8
camera: {eye: [0, 3, 16], target: [0, 0, 0], fov: 50}
entities:
  - name: floor                 # where the spray lands: a collider and a slab to see it by
    mesh: {primitive: box, size: [16, 0.04, 16]}
    transform: {translation: [0, -0.02, 0]}
    material: {color: [0.4, 0.42, 0.45]}
    collider: {plane: {point: [0, 0.02, 0], normal: [0, 1, 0]}, restitution: 0.2, friction: 0.5}
  - name: turntable
    variation:
      rotation:
        times: [0, 4, 8]
        points: [[0, 0, 0], [0, 60, 0], [0, 120, 0], [0, 180, 0],
                 [0, 180, 0], [0, 240, 0], [0, 300, 0], [0, 360, 0]]
    children:
      - name: fountain
        transform: {translation: [2, 0, 0]}
        emitter:
          count: 200000
          position: [0, 0.5, 0]
          speed: [2, 4]
          color: [0.2, 0.4, 0.9]
          color_variation: [0.6, 0.5, 0.1]
          age: [0.5, 4]
          mass: 0.5
        forces:
          - constant: [0, -5, 0]
