#version 330
// An endless ground: a large quad that the renderer recentres under the character each frame.
// The checker is computed from world coordinates, so moving the quad never moves the pattern.
#if defined VERTEX_SHADER
in vec2 in_xz;              // unit quad corners in [-1, 1]
uniform vec2 u_center;      // metres
uniform float u_half_size;  // metres
uniform mat4 u_view_proj;
out vec3 v_world;
void main() {
    vec3 world = vec3(u_center.x + in_xz.x * u_half_size, 0.0, u_center.y + in_xz.y * u_half_size);
    v_world = world;
    gl_Position = u_view_proj * vec4(world, 1.0);
}
#elif defined FRAGMENT_SHADER
in vec3 v_world;
uniform vec3 u_color_a;     // the two checker colours, already lit (the ground is flat: one diffuse term)
uniform vec3 u_color_b;
uniform vec3 u_eye;
uniform vec3 u_sky;
uniform float u_cell;       // checker cell size, metres
uniform float u_fog_start;  // metres from the eye
uniform float u_fog_end;
out vec4 f_color;

void main() {
    vec2 cell = v_world.xz / u_cell;
    // Antialiased checker: blend the two colours over the pixel footprint near cell edges.
    vec2 fw = max(fwidth(cell), vec2(1e-4));
    vec2 tri = abs(fract(cell * 0.5) * 2.0 - 1.0);          // triangle wave, period 2 cells
    vec2 sq = clamp((tri - 0.5) / fw * 2.0 + 0.5, 0.0, 1.0);  // smoothed square wave
    float checker = mix(1.0 - sq.y, sq.y, sq.x);             // sx*sy + (1-sx)*(1-sy)
    vec3 rgb = mix(u_color_a, u_color_b, checker);          // shadow.glsl darkens the ground around the character
    // Fog over the squared distance: no square root per pixel, and a smooth fade all the same.
    vec3 d = v_world - u_eye;
    float fog = clamp((dot(d, d) - u_fog_start * u_fog_start) / (u_fog_end * u_fog_end - u_fog_start * u_fog_start),
                      0.0, 1.0);
    f_color = vec4(mix(rgb, u_sky, fog), 1.0);
}
#endif
