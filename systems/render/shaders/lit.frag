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
#include "shadow.glsl"
uniform int u_depth_only;   // the shadow pass: depth only
void main() {
    if (u_depth_only == 1) {
        f_color = vec4(0.0);
        return;
    }
    vec3 base = mix(u_color, v_color, u_use_vertex_color);
    vec3 n = normalize(v_normal);
    if (dot(n, u_eye - v_world) < 0.0) n = -n;  // the side seen, as shade() lights it
    f_color = vec4(to_srgb(shade(base, n, v_world, key_light_reaching(v_world, n, 4))), 1.0);
}
