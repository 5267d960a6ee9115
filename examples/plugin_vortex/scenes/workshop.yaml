# The workshop plugin's five kinds in one scene: a disc fountain (emitter shape) sprays up under
# gravity and an attractor (force) into a slab (an axis-aligned box collider), a torus
# (mesh primitive) circles the fountain, and a red beacon (drawable) marks the slab's corner.
plugins: [ecs_anim_vortex.workshop:WorkshopPlugin]
seed: 3
timestep_ms: 10
camera: {eye: [0, 2.2, 6], target: [0, 1.2, 0], fov: 50}
entities:
  - name: ground
    collider: {plane: {normal: [0, 1, 0]}, restitution: 0.2, friction: 0.3}
  - name: fountain
    emitter:
      count: 5000
      shape: disc
      radius: 0.4
      speed: [6.5, 7.5]
      color: [0.2, 0.6, 1.0]
      age: [2, 3]
      mass: 0.01
    forces:
      - constant: [0, -0.098, 0]     # gravity on 10 g
      - attractor: {center: [0, 1, 0], strength: 0.004}
  - name: slab
    transform: {translation: [0, 2.2, 0]}
    mesh: {primitive: box, size: [1.6, 0.2, 1.6]}
    material: {color: [0.6, 0.6, 0.65]}
    collider: {aabb: {size: [1.6, 0.2, 1.6]}, restitution: 0.3}
  - name: ring
    transform: {translation: [0, 0.3, 0]}
    mesh: {primitive: torus, major: 0.9, minor: 0.12}
    material: {color: [0.9, 0.7, 0.2]}
  - name: marker
    transform: {translation: [1.2, 0, 1.2]}
    beacon: {size: [0.3, 1.2, 0.3], color: [1.0, 0.1, 0.1]}
