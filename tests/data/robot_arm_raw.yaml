# The raw Bezier form of scenes/robot_arm.yaml as first shipped (with the floor and the base's height it has now): tests/test_curves.py checks that the keyed scene gives the same motion.
# A three-level hierarchy: base -> upper arm -> forearm (-> gripper). Each joint is an
# entity whose rotation is keyframed; children inherit their parent's world matrix.
seed: 0
timestep_ms: 10
duration: 4
camera: {eye: [4, 3, 6], target: [0, 1.5, 0], fov: 45}
entities:
  - name: ground
    transform: {translation: [0, -0.01, 0]}
    mesh: {primitive: plane, size: [6, 6]}
    material: {color: [0.3, 0.31, 0.34], shininess: 0}
  - name: base
    transform: {translation: [0, 0.15, 0]}
    mesh: {primitive: cylinder, radius: 0.6, height: 0.3}
    material: {color: [0.3, 0.3, 0.35]}
    variation:
      rotation:       # the base turns about y: 0 -> 90 -> 0 degrees
        times: [0, 2, 4]
        points: [[0, 0, 0], [0, 30, 0], [0, 60, 0], [0, 90, 0],
                 [0, 90, 0], [0, 60, 0], [0, 30, 0], [0, 0, 0]]
    children:
      - name: upper_arm
        transform: {translation: [0, 0.15, 0]}
        variation:
          rotation:   # shoulder swings about z between 0 and -45 degrees
            times: [0, 1, 2, 3, 4]
            points: [[0, 0, 0], [0, 0, -15], [0, 0, -30], [0, 0, -45],
                     [0, 0, -45], [0, 0, -30], [0, 0, -15], [0, 0, 0],
                     [0, 0, 0], [0, 0, -15], [0, 0, -30], [0, 0, -45],
                     [0, 0, -45], [0, 0, -30], [0, 0, -15], [0, 0, 0]]
        children:
          - name: upper_arm_shape     # a child carries the shape so the joint stays at the pivot
            transform: {translation: [0, 0.75, 0]}
            mesh: {primitive: box, size: [0.3, 1.5, 0.3]}
            material: {color: [0.9, 0.6, 0.1]}
          - name: forearm
            transform: {translation: [0, 1.5, 0]}
            variation:
              rotation:   # elbow bends about z between 0 and 90 degrees
                times: [0, 2, 4]
                points: [[0, 0, 0], [0, 0, 45], [0, 0, 90], [0, 0, 90],
                         [0, 0, 90], [0, 0, 90], [0, 0, 45], [0, 0, 0]]
            children:
              - name: forearm_shape
                transform: {translation: [0, 0.6, 0]}
                mesh: {primitive: box, size: [0.22, 1.2, 0.22]}
                material: {color: [0.2, 0.6, 0.9]}
              - name: gripper
                transform: {translation: [0, 1.2, 0], scale: [1, 1, 1]}
                mesh: {primitive: sphere, radius: 0.15}
                material: {color: [0.9, 0.9, 0.9]}
