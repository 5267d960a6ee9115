# yaml-language-server: $schema=../schema/scene.schema.json
# Characters an animator directs (docs/animation.md). Two copies of the robot of
# scenes/character.glb stand on a floor. "hero" (front) crossfades from the file's own march
# into scenes/walk.bvh retargeted onto it (a BVH on a glTF skeleton) over 0.5 s, from 0.25 s
# to 0.75 s, and layers scenes/wave.bvh on its right arm from 0.2 s: a wave recorded on a
# taller, CMU-named skeleton in a T-pose, retargeted (names, rest pose, hip height) and
# masked to the arm. Foot IK holds both ankles above the floor, so the feet never sink into
# it. Behind on the right, "plain" plays only the march, without IK, for comparison. At t = 1 the hero
# walks with its right hand up, waving.
seed: 0
timestep_ms: 10
duration: 2
camera: {eye: [0.9, 1.5, 3.6], target: [0, 0.85, 0], fov: 40}
lights:
  - {direction: [-1, -2, -1.5], color: [1, 0.95, 0.9], intensity: 0.6}
entities:
  - name: floor
    transform: {translation: [0, -0.015, 0]}
    mesh: {primitive: box, size: [3.4, 0.02, 2.4]}
    material: {color: [0.55, 0.58, 0.6]}
  - name: hero
    transform: {translation: [-0.35, 0, 0.3]}
    gltf: {file: character.glb, animation: null}
    animator:
      clips:
        - {name: march, gltf: 0, weight: {keys: [[0.25, 1], [0.75, 0]], interpolation: linear}}
        - {name: walk, bvh: walk.bvh, offset: 0.5, weight: {keys: [[0.25, 0], [0.75, 1]], interpolation: linear}}
        - {name: wave, bvh: wave.bvh, mask: [RightArm], layer: 1, weight: {keys: [[0.2, 0], [0.6, 1]]}}
    ik:
      - {bones: [LeftUpLeg, LeftLeg, LeftFoot], floor: 0}
      - {bones: [RightUpLeg, RightLeg, RightFoot], floor: 0}
  - name: plain
    transform: {translation: [0.7, 0, -0.45]}
    gltf: {file: character.glb}
