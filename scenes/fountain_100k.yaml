# yaml-language-server: $schema=../schema/scene.schema.json
# A large fountain: 200k particles from a jet that circles the origin on a turntable, so the
# drops in the air (each flies about 1 s) trail behind the nozzle in a spiral arc while those
# that landed lie along the circle; gravity 10 m/s^2 down. Render it as points.
seed: 3
timestep_ms: 10
duration: 8
camera: {eye: [0, 4.4, 5.8], target: [0, 0.3, 0], fov: 50}
entities:
  - name: floor                 # where the spray lands: a collider and a slab to see it by
    mesh: {primitive: box, size: [16, 0.04, 16]}
    transform: {translation: [0, -0.02, 0]}
    material: {color: [0.16, 0.17, 0.2]}     # dark, so the pale drops read on it
    collider: {plane: {point: [0, 0.02, 0], normal: [0, 1, 0]}, restitution: 0.2, friction: 0.5}
  - name: turntable
    variation:
      rotation:
        times: [0, 4, 8]
        points: [[0, 0, 0], [0, 180, 0], [0, 360, 0], [0, 540, 0],     # 135 deg/s: in a drop's
                 [0, 540, 0], [0, 720, 0], [0, 900, 0], [0, 1080, 0]]   # flight the nozzle turns 135 deg
    children:
      - name: fountain
        transform: {translation: [2.5, 0, 0]}
        mesh: {primitive: cylinder, radius: 0.1, height: 0.2}   # the nozzle
        material: {color: [0.55, 0.55, 0.6]}
        emitter:
          count: 200000
          shape: box
          size: [0.1, 0, 0.1]
          position: [0, 0.1, 0]
          velocity: [0, 5, 0]        # a jet: every drop up at 5 m/s, spread by speed below
          speed: [0, 0.3]
          color: [0.2, 0.4, 0.9]
          color_variation: [0.6, 0.5, 0.1]
          age: [1.5, 3]              # lives about 1.65 s: about 1 s up and down, then on the floor
          mass: 0.5
          prewarm: 2                 # seconds simulated before t = 0: a steady jet from the first frame
        forces:
          - constant: [0, -5, 0]
