#version 330
// Lit surfaces: meshes, skins, bone boxes and instanced particle geometry.
uniform vec3 u_color;
uniform float u_use_vertex_color;
in vec3 v_world;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
#include "common.glsl"
#include "lighting.glsl"
void main() {
    vec3 base = mix(u_color, v_color, u_use_vertex_color);
    f_color = vec4(to_srgb(shade(base, normalize(v_normal), v_world, 1.0)), 1.0);
}
