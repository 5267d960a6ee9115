# yaml-language-server: $schema=../schema/scene.schema.json
# Every feature at once: a keyframed hierarchy (a robot arm whose gripper carries a
# particle emitter, so the sparks trail behind its motion), a fountain under gravity and
# wind that splashes on a ball and the ground (colliders), and a figure skinned to the
# shipped motion capture (walk.bvh), walking on the spot.
seed: 3
timestep_ms: 10
duration: 4
camera: {eye: [2.9, 2.3, 5.3], target: [0.1, 0.85, -0.4], fov: 50}
lights:
  - {direction: [-1, -2, -1], color: [1, 0.95, 0.9], intensity: 0.6}
entities:
  - name: ground
    transform: {translation: [0, -0.01, 0]}
    mesh: {primitive: plane, size: [8, 6]}
    material: {color: [0.32, 0.33, 0.36], shininess: 0}
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.3, friction: 0.3}
  - name: ball
    transform: {translation: [-2, 1.2, -1]}
    mesh: {primitive: sphere, radius: 0.35}
    material: {color: [0.8, 0.3, 0.2]}
    collider: {sphere: {center: [0, 0, 0], radius: 0.35}, restitution: 0.5, friction: 0.05}
  - name: arm_base
    transform: {translation: [2, 0.1, -1]}   # on the floor: a cylinder is centred on its origin
    mesh: {primitive: cylinder, radius: 0.4, height: 0.2}
    material: {color: [0.3, 0.3, 0.35]}
    variation:
      rotation:
        times: [0, 2, 4]
        points: [[0, 0, 0], [0, 40, 0], [0, 80, 0], [0, 120, 0],
                 [0, 120, 0], [0, 80, 0], [0, 40, 0], [0, 0, 0]]
    children:
      - name: arm_upper
        transform: {translation: [0, 0.1, 0]}
        variation:
          rotation:
            times: [0, 2, 4]
            points: [[0, 0, 10], [0, 0, -10], [0, 0, -30], [0, 0, -40],
                     [0, 0, -40], [0, 0, -30], [0, 0, -10], [0, 0, 10]]
        children:
          - name: arm_upper_shape
            transform: {translation: [0, 0.5, 0]}
            mesh: {primitive: box, size: [0.2, 1.0, 0.2]}
            material: {color: [0.9, 0.6, 0.1]}
          - name: arm_fore
            transform: {translation: [0, 1.0, 0]}
            variation:
              rotation:
                times: [0, 2, 4]
                points: [[0, 0, 30], [0, 0, 60], [0, 0, 90], [0, 0, 90],
                         [0, 0, 90], [0, 0, 90], [0, 0, 60], [0, 0, 30]]
            children:
              - name: arm_fore_shape
                transform: {translation: [0, 0.4, 0]}
                mesh: {primitive: box, size: [0.15, 0.8, 0.15]}
                material: {color: [0.2, 0.6, 0.9]}
              - name: sparks
                transform: {translation: [0, 0.85, 0]}
                mesh: {primitive: sphere, radius: 0.08}
                material: {color: [1, 0.9, 0.6]}
                emitter: {count: 3000, speed: [0.2, 1.0], color: [1, 0.5, 0.1], color_variation: [0, 0.4, 0.2], age: [0.2, 1.2], mass: 1}
                forces: [{constant: [0, -4, 0]}]
  - name: fountain
    transform: {translation: [-2, 0, -1]}
    emitter: {count: 8000, shape: box, size: [0.1, 0, 0.1], velocity: [0, 5.5, 0], speed: [0, 1.5],
              color: [0.2, 0.4, 0.9], color_variation: [0.2, 0.3, 0.1], age: [1.5, 3], mass: 1,
              prewarm: 2}   # seconds simulated before t = 0: a steady jet from the first frame
    forces: [{constant: [0, -9.81, 0]}, {wind: {direction: [1, 0, 0], strength: 0.8, gust: {amplitude: 0.5, period: 2}}}]
  - name: walker
    transform: {translation: [0, 0, 0.5]}
    children:
      - name: figure
        skeleton: {bvh: walk.bvh, scale: 0.01, bone_size: 0.02}
        children:
          - name: torso
            transform: {translation: [0, 1.195, 0]}   # hips to the neck (0.87 to 1.52 m)
            mesh: {primitive: box, size: [0.34, 0.65, 0.2], subdivide: 3}
            material: {color: [0.25, 0.45, 0.8]}
            skin: {bones: [figure/Hips, figure/Spine, figure/Chest, figure/Neck], max_distance: 0.3}
          - name: head
            transform: {translation: [0, 1.63, 0]}    # on the neck: its bottom at the torso's top
            mesh: {primitive: sphere, radius: 0.12, segments: 24, rings: 12}
            material: {color: [0.9, 0.75, 0.6]}
            skin: {bones: [figure/Neck, figure/Head], max_distance: 0.3}
          - name: left_arm
            transform: {translation: [0.22, 1.175, 0]}
            mesh: {primitive: box, size: [0.09, 0.65, 0.09], subdivide: 3}
            material: {color: [0.9, 0.75, 0.6]}
            skin: {bones: [figure/LeftArm, figure/LeftForeArm, figure/LeftHand], max_distance: 0.15}
          - name: right_arm
            transform: {translation: [-0.22, 1.175, 0]}
            mesh: {primitive: box, size: [0.09, 0.65, 0.09], subdivide: 3}
            material: {color: [0.9, 0.75, 0.6]}
            skin: {bones: [figure/RightArm, figure/RightForeArm, figure/RightHand], max_distance: 0.15}
          - name: left_leg
            transform: {translation: [0.1, 0.47, 0]}
            mesh: {primitive: box, size: [0.13, 0.86, 0.14], subdivide: 3}
            material: {color: [0.2, 0.2, 0.3]}
            skin: {bones: [figure/LeftUpLeg, figure/LeftLeg], max_distance: 0.15}
          - name: right_leg
            transform: {translation: [-0.1, 0.47, 0]}
            mesh: {primitive: box, size: [0.13, 0.86, 0.14], subdivide: 3}
            material: {color: [0.2, 0.2, 0.3]}
            skin: {bones: [figure/RightUpLeg, figure/RightLeg], max_distance: 0.15}
          - name: left_foot
            transform: {translation: [0.1, 0.03, 0.04]}   # the sole on the floor
            mesh: {primitive: box, size: [0.1, 0.06, 0.22], subdivide: 2}
            material: {color: [0.3, 0.2, 0.15]}
            skin: {bones: [figure/LeftLeg, figure/LeftFoot], max_distance: 0.1}
          - name: right_foot
            transform: {translation: [-0.1, 0.03, 0.04]}
            mesh: {primitive: box, size: [0.1, 0.06, 0.22], subdivide: 2}
            material: {color: [0.3, 0.2, 0.15]}
            skin: {bones: [figure/RightLeg, figure/RightFoot], max_distance: 0.1}
