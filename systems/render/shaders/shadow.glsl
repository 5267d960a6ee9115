// The key light's shadow map: how much of the key light reaches a world point (1 = all of it).
// Three things keep a surface from shadowing itself (shadow acne) while it still shadows
// what lies below it, as three.js (normalBias, bias) and Blender's EEVEE (soft shadows,
// bias) do:
// - normal offset: the point is looked up u_shadow_offset metres (about two map texels) out
//   along its normal, scaled by sin(angle to the light): nothing at normal incidence, all of
//   it where the light grazes, where a texel spans the most depth;
// - slope-scaled depth bias: the compared depth is lowered by one texel's worth of depth
//   times (1 + tan(angle)), the depth a flat surface at that angle changes across a texel;
// - a surface facing away from the shadow light (n . l <= 0) is not looked up at all: its
//   own side shades it (the key light's diffuse is 0 there), and with the headlight as key
//   (which shines from nearer the eye than its shadows fall) a map lookup there would only
//   darken it by its own front. The shadow fades in over n . l in [0, 0.2] (the terminator).
// ``taps``: 9 hardware-compared taps (each a 2x2 bilinear comparison) on a 3x3 grid 1.5 texels
// apart soften a surface's shadow edge over about 4 texels (percentage-closer filtering);
// 1 for particles, a few pixels each. Outside the map nothing is shadowed. Needs u_shadows == 1.
uniform sampler2DShadow u_shadow_map;
uniform mat4 u_light_view_proj;
uniform int u_shadows;
uniform float u_shadow_texel;      // 1 / shadow map size
uniform float u_shadow_strength;   // 0..1: how much of the key light a full shadow takes away
uniform float u_shadow_offset;     // metres: looked up this far out along the normal at grazing light
uniform float u_shadow_bias;       // map depth units: one texel of slope at 45 degrees
uniform vec3 u_shadow_towards;     // unit vector towards the light the map was drawn from

float key_light_reaching(vec3 world, vec3 normal, int taps) {
    if (u_shadows == 0) return 1.0;
    float c = dot(normal, u_shadow_towards);
    if (c <= 0.0) return 1.0;
    float sine = sqrt(max(1.0 - c * c, 0.0));
    vec4 p = u_light_view_proj * vec4(world + u_shadow_offset * sine * normal, 1.0);
    vec3 s = p.xyz / p.w * 0.5 + 0.5;
    if (s.x < 0.0 || s.x > 1.0 || s.y < 0.0 || s.y > 1.0 || s.z > 1.0) return 1.0;
    s.z -= u_shadow_bias * (1.0 + min(sine / c, 8.0));
    float sum = 0.0;
    if (taps == 1) {
        sum = texture(u_shadow_map, s);
    } else {
        for (int i = 0; i < 9; ++i) {
            vec2 offset = vec2(float(i % 3) - 1.0, float(i / 3) - 1.0) * 1.5 * u_shadow_texel;
            sum += texture(u_shadow_map, vec3(s.xy + offset, s.z));
        }
        sum /= 9.0;
    }
    float shadowed = mix(1.0 - u_shadow_strength, 1.0, sum);
    return mix(1.0, shadowed, smoothstep(0.0, 0.2, c));
}
