# yaml-language-server: $schema=../schema/scene.schema.json
# The course's particle test: 100 particles from a point, ages 0.1 to 10 s, speeds 0 to 3 m/s,
# colour 0.5 plus up to 1 per channel, gravity 10 m/s^2 down (1 kg particles, 10 N).
seed: 1
timestep_ms: 10
duration: 10
camera: {eye: [0, 2.2, 6], target: [0, 0.7, 0], fov: 45}
entities:
  - name: floor                 # where the drops land: a collider and a slab to see it by
    mesh: {primitive: box, size: [5, 0.04, 5]}
    transform: {translation: [0, -0.02, 0]}   # its top at y = 0, on the grid
    material: {color: [0.45, 0.47, 0.5]}
    collider: {plane: {point: [0, 0.08, 0], normal: [0, 1, 0]}, restitution: 0.3, friction: 0.5}  # balls of 0.06 m rest on it
  - name: fountain              # the point 1 m above the floor
    transform: {translation: [0, 1, 0]}
    emitter:
      count: 100
      position: [0, 0, 0]
      speed: [0, 3]
      color: [0.5, 0.5, 0.5]
      color_variation: [1, 1, 1]
      age: [0.1, 10]
      mass: 1
    forces:
      - constant: [0, -10, 0]
    particle_style: {shape: spheres, size: 0.12}   # 100 particles: drawn as small lit balls to be seen
