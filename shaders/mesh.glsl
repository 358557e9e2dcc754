#version 330
// Instanced "segment" meshes: cylinders, cones, spheres and capsules share one vertex layout.
// A vertex is (x, y, zr, s) in the local frame of a segment a -> b of radius r:
//     world = a + s * (b - a) + r * (x * u + y * v + zr * w)
// where w is the unit axis and u, v complete an orthonormal frame. Spheres have s = 0 and b = a.
#if defined VERTEX_SHADER
in vec4 in_pos;        // x, y, zr: radial offsets in radius units; s: fraction along the segment
in vec3 in_normal;     // normal in the (u, v, w) frame
in vec3 i_a;           // segment start, metres
in vec3 i_b;           // segment end, metres
in float i_radius;     // metres
in vec4 i_color;
uniform mat4 u_view_proj;
out vec3 v_normal;
out vec3 v_world;
out vec4 v_color;
void main() {
    vec3 axis = i_b - i_a;
    float len = length(axis);
    vec3 w = len > 1e-6 ? axis / len : vec3(0.0, 1.0, 0.0);
    // A helper axis that is never parallel to w.
    vec3 h = abs(w.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 u = normalize(cross(h, w));
    vec3 v = cross(w, u);
    vec3 world = i_a + in_pos.w * axis + i_radius * (in_pos.x * u + in_pos.y * v + in_pos.z * w);
    v_normal = in_normal.x * u + in_normal.y * v + in_normal.z * w;
    v_world = world;
    v_color = i_color;
    gl_Position = u_view_proj * vec4(world, 1.0);
}
#elif defined FRAGMENT_SHADER
in vec3 v_normal;
in vec3 v_world;
in vec4 v_color;
uniform vec3 u_light_dir;   // unit vector towards the light
uniform vec3 u_eye;
uniform bool u_below_floor_hidden;  // the ground writes no depth: hide what lies under it here (the camera is above)
out vec4 f_color;
void main() {
#if defined DEPTH_ONLY
    f_color = vec4(1.0);
#else
    if (u_below_floor_hidden && v_world.y < 0.0) discard;
    vec3 n = normalize(v_normal);
    float diffuse = max(dot(n, u_light_dir), 0.0);
    // Hemisphere ambient: sky above, warm ground bounce below.
    vec3 ambient = mix(vec3(0.22, 0.20, 0.18), vec3(0.35, 0.38, 0.45), 0.5 + 0.5 * n.y);
    vec3 view = normalize(u_eye - v_world);
    vec3 half_vec = normalize(u_light_dir + view);
    float spec = pow(max(dot(n, half_vec), 0.0), 32.0) * 0.25;
    vec3 rgb = v_color.rgb * (ambient + 0.85 * diffuse) + vec3(spec);
    f_color = vec4(rgb, v_color.a);
#endif
}
#endif
