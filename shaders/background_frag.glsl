#version 330 core
// Background: the unfiltered environment seen along each camera ray (linear HDR).

#include "common.glsl"

in vec2 v_ndc;
uniform mat4 u_inv_view_proj;
uniform vec3 u_view_forward;
uniform bool u_orthographic;
uniform sampler2D u_env;
uniform float u_env_intensity;
uniform float u_background;
out vec4 f_color;

void main() {
    vec3 d;
    if (u_orthographic) {
        d = u_view_forward;
    } else {
        vec4 near = u_inv_view_proj * vec4(v_ndc, -1.0, 1.0);
        vec4 far = u_inv_view_proj * vec4(v_ndc, 1.0, 1.0);
        d = normalize(far.xyz / far.w - near.xyz / near.w);
    }
    f_color = vec4(textureLod(u_env, equirect_uv(d), 0.0).rgb * u_env_intensity * u_background,
                   1.0);
}
