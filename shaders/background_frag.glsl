#version 330 core
// Background: the unfiltered environment seen along each camera ray (linear HDR, or
// display-encoded with ENCODE). Rendered once per camera/environment/exposure change
// into a cached target that every frame starts from (gonio_fit.viewer.scene).

#include "common.glsl"
#ifdef ENCODE
#include "display.glsl"
#endif

in vec3 v_ray;
uniform sampler2D u_env;
uniform float u_background_scale;  // environment intensity x background brightness
out vec4 f_color;

void main() {
    vec3 radiance = textureLod(u_env, equirect_uv(normalize(v_ray)), 0.0).rgb
        * u_background_scale;
#ifdef ENCODE
    radiance = display_encode(radiance);
#endif
    f_color = vec4(radiance, 1.0);
}
