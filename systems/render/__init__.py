"""Rendering: the render plugin (drawables, styles, camera), the GL side (gfx, shaders), the headless and window hosts, play's overlay and timeline."""
