#version 330
// Impostor spheres: one point sprite per particle, just big enough to cover the sphere's
// silhouette; impostor.frag finds the sphere's surface under each pixel. (A point costs one
// vertex; an instanced quad costs four, and on llvmpipe about twice the frame.)
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_radius;
uniform float u_pixels_per_unit;   // pixels per metre at distance 1 (u_ortho: pixels per metre)
uniform int u_ortho;               // the shadow pass: an orthographic light view
in vec3 in_position;               // the particle's position, world space
in vec3 in_color;
flat out vec3 v_center;            // eye space
flat out vec3 v_color;
flat out int v_tiny;               // under 1.5 pixels across: drawn as one lit pixel, like a point
void main() {
    vec3 center = (u_view * vec4(in_position, 1.0)).xyz;
    float dist = max(length(center), 1e-4);
    // the silhouette is a circle of radius r / sqrt(1 - r^2 / d^2) around the centre's ray
    float r = u_radius;
    float half_size = r / sqrt(max(1.0 - (r * r) / (dist * dist), 1e-3));
    float pixels = u_ortho == 1 ? 2.0 * r * u_pixels_per_unit
                                : 2.0 * half_size * u_pixels_per_unit / max(-center.z, 1e-3);
    v_tiny = pixels < 1.5 ? 1 : 0;
    gl_PointSize = v_tiny == 1 ? 1.0 : min(pixels + 1.0, 255.0);  // + 1: a partly covered pixel each side
    v_center = center;
    v_color = in_color;
    gl_Position = u_proj * vec4(center, 1.0);
}
