#version 330
// Lit surfaces: meshes, skins and bone boxes (one model matrix), or instanced particles
// (u_instanced = 1: an emitter's geometry; each instance scales the mesh by
// u_radius, turns its +y axis along in_ivelocity when u_align = 1, and adds in_offset).
uniform mat4 u_model;
uniform mat3 u_normal_matrix;
uniform mat4 u_view_proj;
uniform int u_instanced;
uniform int u_align;
uniform float u_radius;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in vec3 in_offset;
in vec3 in_icolor;
in vec3 in_ivelocity;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_color;

// The shortest rotation taking +y to the direction of v (identity for v = 0):
// Rodrigues' formula R = I + K + K^2 / (1 + c), K the cross-product matrix of y x d, c = y . d.
mat3 y_along(vec3 v) {
    float len = length(v);
    if (len < 1e-6) return mat3(1.0);
    vec3 d = v / len;
    float c = d.y;
    if (c < -0.9999) return mat3(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);  // half turn about x
    vec3 k = vec3(d.z, 0.0, -d.x);
    mat3 K = mat3(0.0, k.z, -k.y, -k.z, 0.0, k.x, k.y, -k.x, 0.0);  // columns
    return mat3(1.0) + K + K * K / (1.0 + c);
}

void main() {
    vec4 world;
    if (u_instanced == 1) {
        mat3 turn = u_align == 1 ? y_along(in_ivelocity) : mat3(1.0);
        world = vec4(in_offset + turn * (u_radius * in_position), 1.0);
        v_normal = turn * in_normal;
        v_color = in_icolor;
    } else {
        world = u_model * vec4(in_position, 1.0);
        v_normal = u_normal_matrix * in_normal;
        v_color = in_color;
    }
    v_world = world.xyz;
    gl_Position = u_view_proj * world;
}
