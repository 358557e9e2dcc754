#version 330
// An endless ground: a large quad that the renderer recentres under the character each frame.
// The checker is computed from world coordinates, so moving the quad never moves the pattern.
#if defined VERTEX_SHADER
in vec2 in_xz;              // unit quad corners in [-1, 1]
uniform vec2 u_center;      // metres
uniform float u_half_size;  // metres
uniform mat4 u_view_proj;
uniform mat4 u_light_view_proj;
out vec3 v_world;
out vec4 v_light;
void main() {
    vec3 world = vec3(u_center.x + in_xz.x * u_half_size, 0.0, u_center.y + in_xz.y * u_half_size);
    v_world = world;
    v_light = u_light_view_proj * vec4(world, 1.0);
    gl_Position = u_view_proj * vec4(world, 1.0);
}
#elif defined FRAGMENT_SHADER
in vec3 v_world;
in vec4 v_light;
uniform sampler2DShadow u_shadow_map;
uniform vec3 u_light_dir;
uniform vec3 u_eye;
uniform vec3 u_sky;
uniform float u_cell;       // checker cell size, metres
uniform float u_fog_start;  // metres from the eye
uniform float u_fog_end;
out vec4 f_color;

float shadow_factor() {
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    if (p.x <= 0.0 || p.x >= 1.0 || p.y <= 0.0 || p.y >= 1.0 || p.z >= 1.0) return 1.0;
    // 4-tap PCF: soft enough, cheap on software rasterisers.
    vec2 texel = 1.0 / vec2(textureSize(u_shadow_map, 0));
    float lit = 0.0;
    lit += texture(u_shadow_map, vec3(p.xy + vec2(-0.5, -0.5) * texel, p.z - 0.002));
    lit += texture(u_shadow_map, vec3(p.xy + vec2( 0.5, -0.5) * texel, p.z - 0.002));
    lit += texture(u_shadow_map, vec3(p.xy + vec2(-0.5,  0.5) * texel, p.z - 0.002));
    lit += texture(u_shadow_map, vec3(p.xy + vec2( 0.5,  0.5) * texel, p.z - 0.002));
    return lit * 0.25;
}

void main() {
    vec2 cell = v_world.xz / u_cell;
    // Antialiased checker: blend the two colours over the pixel footprint near cell edges.
    vec2 fw = max(fwidth(cell), vec2(1e-4));
    vec2 tri = abs(fract(cell * 0.5) * 2.0 - 1.0);          // triangle wave, period 2 cells
    vec2 sq = clamp((tri - 0.5) / fw * 2.0 + 0.5, 0.0, 1.0);  // smoothed square wave
    float checker = sq.x * sq.y + (1.0 - sq.x) * (1.0 - sq.y);
    vec3 base = mix(vec3(0.46, 0.48, 0.50), vec3(0.62, 0.64, 0.66), checker);
    // Metre grid lines on top of the checker.
    vec2 grid = abs(fract(v_world.xz + 0.5) - 0.5) / max(fwidth(v_world.xz), vec2(1e-4));
    float line = 1.0 - clamp(min(grid.x, grid.y) - 0.5, 0.0, 1.0);
    base = mix(base, vec3(0.36, 0.38, 0.40), line * 0.6);
    float diffuse = max(u_light_dir.y, 0.0);
    float lit = mix(0.45, 1.0, shadow_factor());
    vec3 rgb = base * (0.45 + 0.55 * diffuse * lit) * mix(0.75, 1.0, lit);
    float dist = length(v_world - u_eye);
    float fog = clamp((dist - u_fog_start) / (u_fog_end - u_fog_start), 0.0, 1.0);
    f_color = vec4(mix(rgb, u_sky, fog), 1.0);
}
#endif
