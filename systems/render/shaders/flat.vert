#version 330
// Unlit lines and points: grid, wireframes, streaks, bone outlines, particles.
// Points get a size in metres, attenuated with distance (u_point_size > 0), or a fixed size in
// pixels (u_point_pixels > 0: the points view of a mesh).
uniform mat4 u_model;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_point_size;
uniform float u_pixels_per_unit;
uniform float u_point_pixels;
in vec3 in_position;
in vec3 in_color;
out vec3 v_color;
void main() {
    vec4 eye = u_view * u_model * vec4(in_position, 1.0);
    gl_Position = u_proj * eye;
    gl_PointSize = u_point_pixels > 0.0 ? u_point_pixels
                                        : clamp(u_point_size * u_pixels_per_unit / max(-eye.z, 1e-3), 1.0, 64.0);
    v_color = in_color;
}
