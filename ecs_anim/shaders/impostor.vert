#version 330
// Impostor spheres: one quad per particle (instanced), facing the eye, just big enough for the
// sphere's silhouette; impostor.frag finds the sphere's surface under each pixel.
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_radius;
in vec2 in_corner;    // (-1, -1) .. (1, 1)
in vec3 in_offset;    // the particle's position, world space
in vec3 in_icolor;
out vec3 v_eye_pos;   // the quad's point, eye space
flat out vec3 v_center;
flat out vec3 v_color;
void main() {
    vec3 center = (u_view * vec4(in_offset, 1.0)).xyz;
    float dist = max(length(center), 1e-4);
    vec3 forward = center / dist;
    vec3 side = normalize(abs(forward.y) < 0.99 ? cross(forward, vec3(0.0, 1.0, 0.0)) : cross(forward, vec3(1.0, 0.0, 0.0)));
    vec3 up = cross(side, forward);
    // the silhouette is a circle of radius r / sqrt(1 - r^2 / d^2) in the plane through the centre
    float r = u_radius;
    float half_size = r / sqrt(max(1.0 - (r * r) / (dist * dist), 1e-3));
    vec3 p = center + half_size * (in_corner.x * side + in_corner.y * up);
    v_eye_pos = p;
    v_center = center;
    v_color = in_icolor;
    gl_Position = u_proj * vec4(p, 1.0);
}
