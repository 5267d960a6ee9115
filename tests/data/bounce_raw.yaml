# The raw Bezier form of scenes/bounce.yaml as first shipped: tests/test_curves.py checks that the keyed scene gives the same motion.
# The first test scene: a sphere bounced by four keyframed Bezier segments over 4 s.
# Segments ease out going up and ease in coming down, so the ball slows at the top
# and is fastest at the ground, like a thrown ball.
seed: 0
timestep_ms: 10
duration: 4
camera: {eye: [0, 1.5, 9], target: [0, 1.5, 0], fov: 45}
entities:
  - name: ground
    transform: {translation: [0, -0.01, 0]}   # just below the grid, so the two do not z-fight
    mesh: {primitive: plane, size: [10, 4]}
    material: {color: [0.35, 0.35, 0.4]}
  - name: ball
    transform: {translation: [-3, 0.5, 0]}
    mesh: {primitive: sphere, radius: 0.5}
    material: {color: [0.9, 0.3, 0.1]}
    variation:
      translation:
        times: [0, 1, 2, 3, 4]
        points:
          - [-3.0, 0.5, 0]
          - [-2.5, 2.3, 0]
          - [-2.0, 2.9, 0]
          - [-1.5, 2.9, 0]      # top of the first hop at t = 1
          - [-1.0, 2.9, 0]
          - [-0.5, 2.9, 0]
          - [0.0, 2.3, 0]
          - [0.0, 0.5, 0]         # ground at t = 2
          - [0.0, 0.5, 0]
          - [0.5, 1.7, 0]
          - [1.0, 1.9, 0]
          - [1.5, 1.9, 0]       # lower second hop at t = 3
          - [2.0, 1.9, 0]
          - [2.5, 1.9, 0]
          - [3.0, 1.7, 0]
          - [3.0, 0.5, 0]         # ground at t = 4
