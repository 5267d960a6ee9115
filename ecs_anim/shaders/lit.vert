#version 330
// Lit surfaces: meshes, skins and bone boxes (one model matrix), or instanced spheres
// (u_instanced = 1: each instance adds in_offset and scales by u_radius).
uniform mat4 u_model;
uniform mat3 u_normal_matrix;
uniform mat4 u_view_proj;
uniform int u_instanced;
uniform float u_radius;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in vec3 in_offset;
in vec3 in_icolor;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_color;
void main() {
    vec4 world;
    if (u_instanced == 1) {
        world = vec4(in_offset + u_radius * in_position, 1.0);
        v_normal = in_normal;
        v_color = in_icolor;
    } else {
        world = u_model * vec4(in_position, 1.0);
        v_normal = u_normal_matrix * in_normal;
        v_color = in_color;
    }
    v_world = world.xyz;
    gl_Position = u_view_proj * world;
}
