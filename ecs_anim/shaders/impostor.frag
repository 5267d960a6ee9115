#version 330
// The sphere under the pixel: the eye ray through the pixel (direction d from the projection)
// meets it at t, solving |t d - c|^2 = r^2; shaded like any lit surface, depth-written where
// it is hit, discarded where the ray misses. A sphere under 1.5 pixels across is one pixel,
// lit as the point of the sphere that faces the eye.
uniform mat4 u_proj;
uniform mat4 u_view_inverse;
uniform float u_radius;
uniform vec2 u_viewport;           // pixels
flat in vec3 v_center;
flat in vec3 v_color;
flat in int v_tiny;
out vec4 f_color;
#include "common.glsl"
#include "lighting.glsl"
#include "shadow.glsl"
uniform int u_depth_only;          // the shadow pass: a disc at the centre's depth
void main() {
    if (u_depth_only == 1) {
        vec2 p = gl_PointCoord * 2.0 - 1.0;
        if (v_tiny == 0 && dot(p, p) > 1.0) discard;
        f_color = vec4(0.0);
        gl_FragDepth = gl_FragCoord.z;
        return;
    }
    vec2 ndc = gl_FragCoord.xy / u_viewport * 2.0 - 1.0;
    vec3 d = normalize(vec3(ndc.x / u_proj[0][0], ndc.y / u_proj[1][1], -1.0));
    float b = dot(d, v_center);
    float disc = b * b - dot(v_center, v_center) + u_radius * u_radius;
    if (v_tiny == 1) {
        d = normalize(v_center);
        b = length(v_center);
        disc = u_radius * u_radius;
    } else if (disc < 0.0) {
        discard;
    }
    vec3 hit = (b - sqrt(disc)) * d;
    vec3 normal = (hit - v_center) / u_radius;
    vec4 clip = u_proj * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * (clip.z / clip.w) * gl_DepthRange.diff + 0.5 * (gl_DepthRange.near + gl_DepthRange.far);
    vec3 world = (u_view_inverse * vec4(hit, 1.0)).xyz;
    vec3 world_normal = mat3(u_view_inverse) * normal;
    f_color = vec4(to_srgb(shade(v_color, world_normal, world, key_light_reaching(world, world_normal))), 1.0);
}
