# Keys that repeat (extrapolate): a wheel rolls on for ever from one keyed quarter turn
# (cycle_offset on a quaternion and on its position), a ball hops on a 0.8 s cycle with
# automatic handles at the top and broken ones at the ground, and a box ticks 30 degrees
# every half second (constant keys, cycle_offset).
seed: 0
timestep_ms: 10
duration: 4
camera: {eye: [0, 2.2, 8], target: [0, 0.8, 0], fov: 45}
entities:
  - name: ground
    transform: {translation: [0, -0.01, 0]}
    mesh: {primitive: plane, size: [10, 4]}
    material: {color: [0.35, 0.35, 0.4]}
  - name: wheel
    variation:
      translation:   # a quarter turn of a 0.5 m wheel rolls it pi/4 m
        keys: [[0, [-3, 0.5, 0]], [1, [-2.2146018366025517, 0.5, 0]]]
        interpolation: linear
        extrapolate: cycle_offset
      orientation:   # a quarter turn about -z, [x, y, z, w]
        keys: [[0, [0, 0, 0, 1]], [1, [0, 0, -0.7071067811865476, 0.7071067811865476]]]
        interpolation: linear
        extrapolate: cycle_offset
    children:
      - name: tyre
        transform: {rotation: [90, 0, 0]}   # the cylinder's axis along z
        mesh: {primitive: cylinder, radius: 0.5, height: 0.25}
        material: {color: [0.15, 0.15, 0.18]}
      - name: spoke
        transform: {translation: [0, 0.25, 0.14]}
        mesh: {primitive: box, size: [0.08, 0.5, 0.04]}
        material: {color: [0.95, 0.8, 0.2]}
  - name: hopper
    mesh: {primitive: sphere, radius: 0.3}
    material: {color: [0.9, 0.3, 0.1]}
    variation:
      translation:
        keys:
          - {time: 0, value: [0.5, 0.3, 0], out: [1, [0, 6, 0]]}     # leaves the ground at 6 m/s
          - [0.4, [0.5, 1.5, 0]]                                     # the top: flat
          - {time: 0.8, value: [0.5, 0.3, 0], in: [-1, [0, 6, 0]]}   # lands at 6 m/s
        extrapolate: cycle
  - name: ticker
    transform: {translation: [2.8, 0.4, 0]}
    mesh: {primitive: box, size: [0.8, 0.8, 0.8]}
    material: {color: [0.2, 0.6, 0.9]}
    variation:
      rotation:      # holds, then jumps 30 degrees about y every 0.5 s
        keys: [[0, [0, 0, 0]], [0.5, [0, 30, 0]]]
        interpolation: constant
        extrapolate: cycle_offset
