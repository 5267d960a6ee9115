# The first test scene: a sphere bounced by five keys over 4 s. The tops have automatic
# (auto-clamped) handles, so the ball slows and turns there; the ground keys have broken
# handles (in and out), so it leaves the ground as fast as it came, like a thrown ball.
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
      translation:   # where the ball is on each beat; the handles shape the throw and the bounce
        keys:
          - {time: 0, value: [-3, 0.5, 0], out: [1, [2, 5.4, 0]]}     # thrown up at 5.4 m/s, 2 m/s along x
          - [1, [-1, 2.9, 0]]       # top of the first hop: automatic handles, flat at the top
          - {time: 2, value: [0, 0.5, 0], in: [-1, [-1.5, 5.4, 0]], out: [1, [1.5, 3.6, 0]]}   # the bounce: broken handles
          - [3, [2, 1.9, 0]]        # lower second hop
          - {time: 4, value: [3, 0.5, 0], in: [-1, [-1, 3.6, 0]]}     # lands falling at 3.6 m/s
