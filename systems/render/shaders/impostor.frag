#version 330
// The sphere under a sprite pixel: the sprite coordinate p (unit disc) is the sphere's point
// n = p.x right + p.y up + sqrt(1 - |p|^2) towards the eye, in a frame that faces the eye from
// the centre (exact for the silhouette, the small perspective skew of a sphere off the view
// axis ignored). Lit like any surface (lighting.glsl, shadow.glsl), depth-written at the
// point, discarded outside the disc. A one-pixel sprite is the point facing the eye. (The
// shadow pass draws a sphere as a round point of its diameter: see gfx.Renderer.draw_points.)
uniform mat4 u_proj;
uniform mat4 u_view_inverse;
uniform float u_radius;
flat in vec3 v_center;
flat in vec3 v_color;
out vec4 f_color;
#ifdef SMALL_SPRITES
// a sprite of a few pixels, lit in impostor.vert: a disc of its colour at its front depth
flat in float v_depth;
void main() {
    vec2 p = vec2(gl_PointCoord.x * 2.0 - 1.0, 1.0 - gl_PointCoord.y * 2.0);
    if (dot(p, p) > 1.0) discard;
    gl_FragDepth = v_depth;
    f_color = vec4(v_color, 1.0);
}
#else
#include "common.glsl"
#include "lighting.glsl"
#include "shadow.glsl"
void main() {
    vec2 p = vec2(gl_PointCoord.x * 2.0 - 1.0, 1.0 - gl_PointCoord.y * 2.0);
    float q = dot(p, p);
    if (q > 1.0) discard;
    vec3 towards_eye = -normalize(v_center);
    vec3 right = normalize(abs(towards_eye.y) < 0.99 ? cross(vec3(0.0, 1.0, 0.0), towards_eye)
                                                     : cross(vec3(1.0, 0.0, 0.0), towards_eye));
    vec3 up = cross(towards_eye, right);
    vec3 normal = p.x * right + p.y * up + sqrt(1.0 - q) * towards_eye;
    vec3 hit = v_center + u_radius * normal;
    vec4 clip = u_proj * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * (clip.z / clip.w) * gl_DepthRange.diff + 0.5 * (gl_DepthRange.near + gl_DepthRange.far);
    vec3 world = (u_view_inverse * vec4(hit, 1.0)).xyz;
    vec3 world_normal = mat3(u_view_inverse) * normal;
    f_color = vec4(to_srgb(shade(v_color, world_normal, world, key_light_reaching(world, world_normal, 1))), 1.0);
}
#endif
