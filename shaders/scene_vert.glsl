#version 330 core
// Scene vertex shader: world position, normal and material for per-pixel shading; with
// PER_VERTEX defined, also the paper's per-vertex subsurface colour (section 4).

#include "common.glsl"

in vec3 in_position;
in vec3 in_normal;
in float in_material;

uniform mat4 u_view_proj;
uniform vec3 u_camera_pos;
uniform vec3 u_view_forward;
uniform bool u_orthographic;
uniform vec3 u_light_dir;

out vec3 v_world;
out vec3 v_normal;
flat out int v_material;
#ifdef PER_VERTEX
out vec3 v_subsurface;
#endif

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_material = int(in_material + 0.5);
#ifdef PER_VERTEX
    vec3 V = u_orthographic ? -u_view_forward : normalize(u_camera_pos - in_position);
    vec3 N = normalize(in_normal);
    v_subsurface = subsurface_exact(aspecular_deg(N, normalize(u_light_dir), V))
        * max(dot(N, normalize(u_light_dir)), 0.0);
#endif
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
