#version 330 core
// Background: the unfiltered environment seen along each camera ray (linear HDR, or
// display-encoded with ENCODE), with the key light drawn where it sits in the
// environment (a disk of its angular radius and the radiance that gives its
// irradiance), so the light the paint shows is a light the viewer sees. Rendered once
// per camera/environment/exposure change into a cached texture that every frame
// composites behind the object (gonio_fit.viewer.render.scene).

#include "common.glsl"
#ifdef ENCODE
#include "display.glsl"
#endif

in vec3 v_ray;
uniform sampler2D u_env;
uniform float u_background_scale;  // environment intensity x background brightness
uniform vec3 u_key_dir;
uniform float u_key_cos_radius;   // cos of the key light's angular radius
uniform float u_key_radiance;     // 0: no key light drawn
out vec4 f_color;

void main() {
    vec3 ray = normalize(v_ray);
    vec3 radiance = textureLod(u_env, equirect_uv(ray), 0.0).rgb * u_background_scale;
    if (u_key_radiance > 0.0 && dot(ray, u_key_dir) >= u_key_cos_radius) {
        radiance += vec3(u_key_radiance);
    }
#ifdef ENCODE
    radiance = display_encode(radiance);
#endif
    f_color = vec4(radiance, 1.0);
}
