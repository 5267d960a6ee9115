"""Bake: simulate once into a Zarr cache, read it back, and render frames through Dask."""
