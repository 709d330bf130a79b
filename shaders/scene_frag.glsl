#version 330 core
// Scene fragment shader: the metallic reflection model per pixel (Westlund & Meyer
// 2001 as in Shimizu, Meyer & Wingard 2.2 and 4), written to a linear HDR target.
//
//   L = subsurface(theta) E max(N.L, 0) + ambient * flop_rgb (u_ambient_rgb)
//     + weight * F(N.V) * (E * D_n'(L . R) + env_n(R))
//
// theta: aspecular angle (eq. 4), per pixel; subsurface from the baked 1-D LUT
// (default), exactly (EXACT) or interpolated from the vertices (PER_VERTEX, the
// paper's method). D_n: the normalised Phong lobe; R: mirror of the view direction;
// env_n: the environment prefiltered with D_n (two ladder levels blended).
// Area light (u_light_radius > 0, a uniform disk of that angular radius): the
// subsurface term averages the light's centre (weight 1/4) and six points at
// radius sqrt(2/3) of the disk (weight 1/8 each; same first and second moments as
// the disk), and the specular term widens the lobe, n' = 1 / (1/n + radius^2 / 4).

#include "common.glsl"

in vec3 v_world;
in vec3 v_normal;
#ifdef PER_VERTEX
in vec3 v_subsurface;
#endif

uniform vec3 u_camera_pos;
uniform vec3 u_view_forward;
uniform bool u_orthographic;
uniform vec3 u_light_dir;
uniform float u_light_intensity;
uniform float u_light_radius;
uniform float u_exponent;
uniform float u_weight;
uniform float u_coat_index;
uniform vec3 u_ambient_rgb;
uniform float u_env_intensity;
uniform sampler2D u_env_lo;
uniform sampler2D u_env_hi;
uniform float u_env_mix;
uniform bool u_debug_gamut;

out vec4 f_color;

vec3 subsurface(float theta) {
#ifdef EXACT
    return subsurface_exact(theta);
#else
    return subsurface_lut(theta);
#endif
}

void main() {
    vec3 N = normalize(v_normal);
    vec3 V = u_orthographic ? -u_view_forward : normalize(u_camera_pos - v_world);
    if (dot(N, V) < 0.0) {
        N = -N;  // open meshes (panels) seen from behind
    }
    vec3 L = normalize(u_light_dir);
    float theta = aspecular_deg(N, L, V);
    vec3 sub;
    vec3 colour_at_theta;
#ifdef PER_VERTEX
    sub = v_subsurface;
    colour_at_theta = subsurface_exact(theta);
#else
    colour_at_theta = subsurface(theta);
    if (u_light_radius > 0.0) {
        vec3 t1 = normalize(abs(L.y) < 0.99 ? cross(L, vec3(0.0, 1.0, 0.0))
                                            : cross(L, vec3(1.0, 0.0, 0.0)));
        vec3 t2 = cross(L, t1);
        sub = 0.25 * colour_at_theta * max(dot(N, L), 0.0);
        float r = tan(u_light_radius * 0.816496580927726);
        for (int k = 0; k < 6; ++k) {
            float a = float(k) * PI / 3.0;
            vec3 Lk = normalize(L + r * (cos(a) * t1 + sin(a) * t2));
            sub += 0.125 * subsurface(aspecular_deg(N, Lk, V)) * max(dot(N, Lk), 0.0);
        }
    } else {
        sub = colour_at_theta * max(dot(N, L), 0.0);
    }
#endif
    vec3 radiance = sub * u_light_intensity + u_ambient_rgb;

    vec3 R = reflect(-V, N);
    float n_eff = 1.0 / (1.0 / u_exponent + 0.25 * u_light_radius * u_light_radius);
    float light_spec = u_light_intensity * phong_lobe(dot(L, R), n_eff)
        * step(0.0, dot(N, L));
    vec2 uv = equirect_uv(R);
    vec3 env = mix(textureLod(u_env_lo, uv, 0.0).rgb, textureLod(u_env_hi, uv, 0.0).rgb,
                   u_env_mix) * u_env_intensity;
    float F = fresnel_dielectric(dot(N, V), u_coat_index);
    radiance += u_weight * F * (vec3(light_spec) + env);

    if (u_debug_gamut) {
        // Out of the display gamut: a negative linear component of the subsurface
        // colour. Shown as magenta/black stripes; in-gamut pixels as grey luminance.
        bool outside = min(colour_at_theta.r, min(colour_at_theta.g, colour_at_theta.b)) < -1e-4;
        float y = dot(radiance, vec3(0.2126, 0.7152, 0.0722));
        float stripe = step(0.5, fract((gl_FragCoord.x + gl_FragCoord.y) / 8.0));
        radiance = outside ? vec3(1.0, 0.0, 1.0) * stripe : vec3(y);
    }
    f_color = vec4(radiance, 1.0);
}
