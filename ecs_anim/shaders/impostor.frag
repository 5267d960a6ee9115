#version 330
// The sphere under the pixel: the ray from the eye through the quad's point meets it at t,
// solving |t d - c|^2 = r^2; shaded like any lit surface and depth-written where it is hit.
uniform mat4 u_proj;
uniform mat4 u_view_inverse;
uniform float u_radius;
in vec3 v_eye_pos;
flat in vec3 v_center;
flat in vec3 v_color;
out vec4 f_color;
#include "common.glsl"
#include "lighting.glsl"
void main() {
    vec3 d = normalize(v_eye_pos);
    float b = dot(d, v_center);
    float disc = b * b - dot(v_center, v_center) + u_radius * u_radius;
    if (disc < 0.0) discard;
    vec3 hit = (b - sqrt(disc)) * d;
    vec3 normal = (hit - v_center) / u_radius;
    vec4 clip = u_proj * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * (clip.z / clip.w) * gl_DepthRange.diff + 0.5 * (gl_DepthRange.near + gl_DepthRange.far);
    vec3 world = (u_view_inverse * vec4(hit, 1.0)).xyz;
    vec3 world_normal = mat3(u_view_inverse) * normal;
    f_color = vec4(to_srgb(shade(v_color, world_normal, world, 1.0)), 1.0);
}
