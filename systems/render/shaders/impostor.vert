#version 330
// Impostor spheres: one point sprite per particle, as many pixels across as the sphere's
// silhouette (exactly as many as a points-style particle of that size, so the two cost about
// the same); impostor.frag lights each pixel as the sphere's surface under it. (An instanced
// quad costs four vertices a particle, and on llvmpipe about twice the frame.)
// A pool is drawn in two passes over the same buffer, each culling the other's sprites:
// compiled with SMALL_SPRITES, the sprites at most SMALL_SPRITE pixels across, lit once here
// at the sphere's point facing the eye (a sphere a few pixels wide shows no shading across
// it, and per-pixel lighting of hundreds of thousands of them was most of the frame:
// llvmpipe runs both sides of a branch, so the two kinds need two programs); without it, the
// larger ones, lit per pixel.
#define SMALL_SPRITE 3.0
uniform mat4 u_view;
uniform mat4 u_proj;
uniform mat4 u_view_inverse;
uniform float u_radius;
uniform float u_pixels_per_unit;   // pixels per metre at distance 1
in vec3 in_position;               // the particle's position, world space
in vec3 in_color;
flat out vec3 v_center;            // eye space
flat out vec3 v_color;             // linear; SMALL_SPRITES: sRGB, lit
#ifdef SMALL_SPRITES
flat out float v_depth;            // window depth of the sphere's point facing the eye
#include "common.glsl"
#include "lighting.glsl"
#include "shadow.glsl"
#endif
void main() {
    vec3 center = (u_view * vec4(in_position, 1.0)).xyz;
    float dist = max(length(center), 1e-4);
    // the silhouette is a circle of radius r / sqrt(1 - r^2 / d^2) around the centre's ray
    float r = u_radius;
    float half_size = r / sqrt(max(1.0 - (r * r) / (dist * dist), 1e-3));
    float pixels = 2.0 * half_size * u_pixels_per_unit / max(-center.z, 1e-3);
    gl_PointSize = clamp(pixels, 1.0, 255.0);
    v_center = center;
    v_color = in_color;
    gl_Position = u_proj * vec4(center, 1.0);
#ifdef SMALL_SPRITES
    if (pixels > SMALL_SPRITE) {
        gl_Position = vec4(0.0, 0.0, 2.0, 1.0);  // beyond the far plane: clipped (the other pass draws it)
        return;
    }
    vec3 towards_eye = -center / dist;
    vec3 hit = center + r * towards_eye;
    vec4 clip = u_proj * vec4(hit, 1.0);
    v_depth = 0.5 * (clip.z / clip.w) * gl_DepthRange.diff + 0.5 * (gl_DepthRange.near + gl_DepthRange.far);
    vec3 world = (u_view_inverse * vec4(hit, 1.0)).xyz;
    vec3 world_normal = mat3(u_view_inverse) * towards_eye;
    v_color = to_srgb(shade(in_color, world_normal, world, key_light_reaching(world, world_normal, 1)));
#else
    if (pixels <= SMALL_SPRITE) gl_Position = vec4(0.0, 0.0, 2.0, 1.0);
#endif
}
