"""USD: export of the animation for Blender, Houdini and usdview (usd-core)."""
