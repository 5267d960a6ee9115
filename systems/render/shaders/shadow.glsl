// The key light's shadow map: how much of the key light reaches a world point (1 = all of it).
// The point is moved out along its normal by about two map texels first (normal-offset
// shadows: a surface does not shadow itself at grazing light). ``taps``: 4 hardware-compared
// taps (each a 2x2 bilinear comparison) soften a surface's shadow edge; 1 for particles, a few
// pixels each. Outside the map nothing is shadowed. Needs lighting.glsl's u_shadows == 1 to sample at all.
uniform sampler2DShadow u_shadow_map;
uniform mat4 u_light_view_proj;
uniform int u_shadows;
uniform float u_shadow_texel;      // 1 / shadow map size
uniform float u_shadow_strength;   // 0..1: how much of the key light a full shadow takes away
uniform float u_shadow_offset;     // metres: looked up this far out along the normal (no acne)

float key_light_reaching(vec3 world, vec3 normal, int taps) {
    if (u_shadows == 0) return 1.0;
    vec4 p = u_light_view_proj * vec4(world + u_shadow_offset * normal, 1.0);
    vec3 s = p.xyz / p.w * 0.5 + 0.5;
    if (s.x < 0.0 || s.x > 1.0 || s.y < 0.0 || s.y > 1.0 || s.z > 1.0) return 1.0;
    float sum = 0.0;
    if (taps == 1) {
        sum = texture(u_shadow_map, s);
    } else {
        for (int i = 0; i < 4; ++i) {
            vec2 offset = (vec2(float(i & 1), float(i >> 1)) - 0.5) * 1.5 * u_shadow_texel;
            sum += texture(u_shadow_map, vec3(s.xy + offset, s.z));
        }
        sum /= 4.0;
    }
    return mix(1.0 - u_shadow_strength, 1.0, sum);
}
