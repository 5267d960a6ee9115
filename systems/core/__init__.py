"""Core: transforms, variations, meshes, materials, keyframing, propagation and the stage names."""
