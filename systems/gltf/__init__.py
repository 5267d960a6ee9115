"""glTF 2.0: the reader, the ``gltf:`` plugin, its animation system and the exporter."""
