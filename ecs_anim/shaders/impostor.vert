#version 330
// Impostor spheres: one point sprite per particle, as many pixels across as the sphere's
// silhouette (exactly as many as a points-style particle of that size, so the two cost about
// the same); impostor.frag lights each pixel as the sphere's surface under it. (An instanced
// quad costs four vertices a particle, and on llvmpipe about twice the frame.)
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_radius;
uniform float u_pixels_per_unit;   // pixels per metre at distance 1
in vec3 in_position;               // the particle's position, world space
in vec3 in_color;
flat out vec3 v_center;            // eye space
flat out vec3 v_color;
void main() {
    vec3 center = (u_view * vec4(in_position, 1.0)).xyz;
    float dist = max(length(center), 1e-4);
    // the silhouette is a circle of radius r / sqrt(1 - r^2 / d^2) around the centre's ray
    float r = u_radius;
    float half_size = r / sqrt(max(1.0 - (r * r) / (dist * dist), 1e-3));
    float pixels = 2.0 * half_size * u_pixels_per_unit / max(-center.z, 1e-3);
    gl_PointSize = clamp(pixels, 1.0, 255.0);
    v_center = center;
    v_color = in_color;
    gl_Position = u_proj * vec4(center, 1.0);
}
