"""Skinning: bones, skins, linear blend skinning and its kernel, and the BVH reader."""
