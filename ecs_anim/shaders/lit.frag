#version 330
// Blinn-Phong: an ambient term plus up to 8 lights (w = 0: direction towards the light,
// w = 1: a point light's position), two-sided so open meshes look right from behind.
#define MAX_LIGHTS 8
uniform vec3 u_eye;
uniform vec3 u_color;
uniform float u_use_vertex_color;
uniform float u_shininess;
uniform float u_ambient;
uniform int u_light_count;
uniform vec4 u_light_position[MAX_LIGHTS];
uniform vec3 u_light_color[MAX_LIGHTS];
in vec3 v_world;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
#include "common.glsl"
void main() {
    vec3 base = mix(u_color, v_color, u_use_vertex_color);
    vec3 n = normalize(v_normal);
    vec3 to_eye = normalize(u_eye - v_world);
    if (dot(n, to_eye) < 0.0) n = -n;
    vec3 c = u_ambient * base;
    for (int i = 0; i < u_light_count; ++i) {
        vec4 lp = u_light_position[i];
        vec3 to_light = lp.w == 0.0 ? normalize(lp.xyz) : normalize(lp.xyz - v_world);
        float diffuse = max(dot(n, to_light), 0.0);
        float specular = 0.0;
        if (u_shininess > 0.0 && diffuse > 0.0) {
            specular = 0.3 * pow(max(dot(n, normalize(to_light + to_eye)), 0.0), u_shininess);
        }
        c += u_light_color[i] * (base * diffuse + vec3(specular));
    }
    f_color = vec4(to_srgb(c), 1.0);
}
