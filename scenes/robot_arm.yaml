# yaml-language-server: $schema=../schema/scene.schema.json
# A three-level hierarchy: base -> upper arm -> forearm (-> gripper). Each joint is an
# entity whose rotation is keyed (the base as a quaternion, the arms in Euler degrees);
# children inherit their parent's world matrix.
seed: 0
timestep_ms: 10
duration: 4
camera: {eye: [4, 3, 6], target: [0, 1.5, 0], fov: 45}
entities:
  - name: ground            # a floor to stand on, so contact and shadows read
    transform: {translation: [0, -0.01, 0]}   # just below the grid, so the two do not z-fight
    mesh: {primitive: plane, size: [6, 6]}
    material: {color: [0.3, 0.31, 0.34], shininess: 0}
  - name: base
    transform: {translation: [0, 0.15, 0]}   # on the floor: a cylinder is centred on its origin
    mesh: {primitive: cylinder, radius: 0.6, height: 0.3}
    material: {color: [0.3, 0.3, 0.35]}
    variation:
      orientation:    # the base turns about y: 0 -> 90 -> 0 degrees, quaternion keys [x, y, z, w] (slerp)
        keys: [[0, [0, 0, 0, 1]], [2, [0, 0.7071067811865476, 0, 0.7071067811865476]], [4, [0, 0, 0, 1]]]
        interpolation: linear
    children:
      - name: upper_arm
        transform: {translation: [0, 0.15, 0]}
        variation:
          rotation:   # shoulder swings about z between 0 and -45 degrees, Euler keys
            keys: [[0, [0, 0, 0]], [1, [0, 0, -45]], [2, [0, 0, 0]], [3, [0, 0, -45]], [4, [0, 0, 0]]]
            interpolation: linear
        children:
          - name: upper_arm_shape     # a child carries the shape so the joint stays at the pivot
            transform: {translation: [0, 0.75, 0]}
            mesh: {primitive: box, size: [0.3, 1.5, 0.3]}
            material: {color: [0.9, 0.6, 0.1]}
          - name: forearm
            transform: {translation: [0, 1.5, 0]}
            variation:
              rotation:   # elbow bends about z to 90 degrees and back, easing in at the top
                keys:
                  - {time: 0, value: [0, 0, 0], out: [1, [0, 0, 67.5]]}   # starts at 67.5 deg/s
                  - [2, [0, 0, 90]]                                       # automatic: flat at the top
                  - {time: 4, value: [0, 0, 0], in: [-1, [0, 0, 67.5]]}
            children:
              - name: forearm_shape
                transform: {translation: [0, 0.6, 0]}
                mesh: {primitive: box, size: [0.22, 1.2, 0.22]}
                material: {color: [0.2, 0.6, 0.9]}
              - name: gripper
                transform: {translation: [0, 1.2, 0], scale: [1, 1, 1]}
                mesh: {primitive: sphere, radius: 0.15}
                material: {color: [0.9, 0.9, 0.9]}
