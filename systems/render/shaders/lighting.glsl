// Blinn-Phong for every lit surface: an ambient term plus up to 8 lights (w = 0: direction
// towards the light, w = 1: a point light's position), two-sided so open meshes look right
// from behind. The key light's (u_key_light) share is scaled by ``key_light``, the shadow
// term of shadow.glsl.
#define MAX_LIGHTS 8
uniform vec3 u_eye;
uniform float u_shininess;
uniform float u_ambient;
uniform int u_light_count;
uniform vec4 u_light_position[MAX_LIGHTS];
uniform vec3 u_light_color[MAX_LIGHTS];
uniform int u_key_light;

vec3 shade(vec3 base, vec3 n, vec3 world, float key_light) {
    vec3 to_eye = normalize(u_eye - world);
    if (dot(n, to_eye) < 0.0) n = -n;
    vec3 c = u_ambient * base;
    for (int i = 0; i < u_light_count; ++i) {
        vec4 lp = u_light_position[i];
        vec3 to_light = lp.w == 0.0 ? normalize(lp.xyz) : normalize(lp.xyz - world);
        float diffuse = max(dot(n, to_light), 0.0);
        float specular = 0.0;
        if (u_shininess > 0.0 && diffuse > 0.0) {
            specular = 0.3 * pow(max(dot(n, normalize(to_light + to_eye)), 0.0), u_shininess);
        }
        float lit = i == u_key_light ? key_light : 1.0;
        c += lit * u_light_color[i] * (base * diffuse + vec3(specular));
    }
    return c;
}
