#version 330
uniform vec3 u_color;
uniform float u_use_vertex_color;
uniform int u_round_points;
in vec3 v_color;
out vec4 f_color;
#include "common.glsl"
void main() {
    if (u_round_points == 1) {
        vec2 p = gl_PointCoord * 2.0 - 1.0;
        if (dot(p, p) > 1.0) discard;
    }
    f_color = vec4(to_srgb(mix(u_color, v_color, u_use_vertex_color)), 1.0);
}
