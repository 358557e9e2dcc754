#version 330
// The character's shadow: a square of ground around it, just above the ground, that looks up the shadow map and
// darkens what is below by alpha blending. Only this small patch pays for the shadow-map taps, not the whole ground.
#if defined VERTEX_SHADER
in vec2 in_xz;              // unit quad corners in [-1, 1]
uniform vec2 u_center;      // metres
uniform float u_half_size;  // metres
uniform mat4 u_view_proj;
uniform mat4 u_light_view_proj;
out vec4 v_light;
void main() {
    vec3 world = vec3(u_center.x + in_xz.x * u_half_size, 0.002, u_center.y + in_xz.y * u_half_size);
    v_light = u_light_view_proj * vec4(world, 1.0);
    gl_Position = u_view_proj * vec4(world, 1.0);
}
#elif defined FRAGMENT_SHADER
in vec4 v_light;
uniform sampler2DShadow u_shadow_map;
uniform float u_strength;   // how much a full shadow darkens the ground (0..1)
out vec4 f_color;
void main() {
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    // One tap: the shadow sampler filters linearly, which already blends 2x2 depth comparisons (soft edge).
    float lit = texture(u_shadow_map, vec3(p.xy, p.z - 0.002));
    float shade = (1.0 - lit) * u_strength;
    if (shade <= 0.0) discard;
    f_color = vec4(0.0, 0.0, 0.0, shade);
}
#endif
