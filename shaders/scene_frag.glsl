#version 330 core
// Scene fragment shader: the metallic reflection model per pixel (Westlund & Meyer
// 2001 as in Shimizu, Meyer & Wingard 2.2 and 4), written to a linear HDR target, or
// display-encoded (tone map + sRGB curve, display.glsl) when ENCODE is defined.
//
//   L = subsurface(theta) u_light_scale max(N.L, 0) + ambient * flop_rgb (u_ambient_rgb)
//     + weight * F(N.V) * (E (n'+1)/(2 pi) max(L.R, 0)^n' + env_n(R))
//
// theta: aspecular angle (eq. 4), per pixel; subsurface from the baked 1-D LUT
// (default), exactly (EXACT) or interpolated from the vertices (PER_VERTEX, the
// paper's method). R: mirror of the view direction; env_n: the environment
// prefiltered with the normalised Phong lobe D_n: one map (the two ladder levels
// blended exactly on the CPU once per gloss change), or with ENV_PAIR two maps
// blended here (level pairs without a common grid). NO_COAT (gloss 0) drops the
// first surface and its texture fetch.
//
// Area light (a uniform disk of angular radius rho around L), modelled with what is
// uniform over the frame, on the CPU (gonio_fit.viewer.scene):
// - subsurface: the LUT texel at theta0 holds the disk average of the curve over the
//   disk points' aspecular angles (which depend on theta0 and rho only), and
//   u_light_scale = E (1 + cos rho) / 2 is the disk average of N . L_k / N . L; the
//   product of the two averages drops their covariance, a relative error of about
//   rho^2 / 4 |d ln c / d theta| (3e-4 at rho = 2 degrees);
// - specular: the lobe widened to n' = 1 / (1/n + rho^2 / 4), u_light_spec = E (n'+1)/(2 pi).
// EXACT keeps a per-pixel disk quadrature as the reference: the centre (weight 1/4)
// and six points at radius sqrt(2/3) rho (weight 1/8 each; the disk's first and
// second moments).

#include "common.glsl"
#ifdef ENCODE
#include "display.glsl"
#endif

in vec3 v_world;
in vec3 v_normal;
#ifdef PER_VERTEX
in vec3 v_subsurface;
#endif

uniform vec3 u_camera_pos;
uniform vec3 u_view_forward;
uniform bool u_orthographic;
uniform vec3 u_light_dir;
uniform float u_light_scale;
uniform float u_light_radius;
uniform vec3 u_ambient_rgb;
uniform bool u_debug_gamut;
#ifndef NO_COAT
uniform float u_light_spec;
uniform float u_exponent_eff;
uniform float u_weight;
uniform float u_coat_index;
uniform float u_env_intensity;
uniform sampler2D u_env;
#ifdef ENV_PAIR
uniform sampler2D u_env_hi;
uniform float u_env_mix;
#endif
#endif

out vec4 f_color;

void main() {
    vec3 N = normalize(v_normal);
    vec3 V = u_orthographic ? -u_view_forward : normalize(u_camera_pos - v_world);
    if (dot(N, V) < 0.0) {
        N = -N;  // open meshes (panels) seen from behind
    }
    vec3 L = u_light_dir;
    float theta = aspecular_deg(N, L, V);
    vec3 sub;
    vec3 colour_at_theta;
#if defined(PER_VERTEX)
    sub = v_subsurface;
    colour_at_theta = subsurface_exact(theta);
#elif defined(EXACT)
    colour_at_theta = subsurface_exact(theta);
    if (u_light_radius > 0.0) {
        vec3 t1 = normalize(abs(L.y) < 0.99 ? cross(L, vec3(0.0, 1.0, 0.0))
                                            : cross(L, vec3(1.0, 0.0, 0.0)));
        vec3 t2 = cross(L, t1);
        sub = 0.25 * colour_at_theta * max(dot(N, L), 0.0);
        float r = tan(u_light_radius * 0.816496580927726);
        for (int k = 0; k < 6; ++k) {
            float a = float(k) * PI / 3.0;
            vec3 Lk = normalize(L + r * (cos(a) * t1 + sin(a) * t2));
            sub += 0.125 * subsurface_exact(aspecular_deg(N, Lk, V)) * max(dot(N, Lk), 0.0);
        }
    } else {
        sub = colour_at_theta * max(dot(N, L), 0.0);
    }
#else
    colour_at_theta = subsurface_lut(theta);
    sub = colour_at_theta * max(dot(N, L), 0.0);
#endif
    vec3 radiance = sub * u_light_scale + u_ambient_rgb;

#ifndef NO_COAT
    vec3 R = reflect(-V, N);
    float light_spec = u_light_spec * pow(max(dot(L, R), 0.0), u_exponent_eff)
        * step(0.0, dot(N, L));
    vec2 uv = equirect_uv(R);
#ifdef ENV_PAIR
    vec3 env = mix(textureLod(u_env, uv, 0.0).rgb, textureLod(u_env_hi, uv, 0.0).rgb,
                   u_env_mix) * u_env_intensity;
#else
    vec3 env = textureLod(u_env, uv, 0.0).rgb * u_env_intensity;
#endif
    float F = fresnel_dielectric(dot(N, V), u_coat_index);
    radiance += u_weight * F * (vec3(light_spec) + env);
#endif

    if (u_debug_gamut) {
        // Out of the display gamut: a negative linear component of the subsurface
        // colour. Shown as magenta/black stripes; in-gamut pixels as grey luminance.
        bool outside = min(colour_at_theta.r, min(colour_at_theta.g, colour_at_theta.b)) < -1e-4;
        float y = dot(radiance, vec3(0.2126, 0.7152, 0.0722));
        float stripe = step(0.5, fract((gl_FragCoord.x + gl_FragCoord.y) / 8.0));
        radiance = outside ? vec3(1.0, 0.0, 1.0) * stripe : vec3(y);
    }
#ifdef ENCODE
    radiance = display_encode(radiance);
#endif
    f_color = vec4(radiance, 1.0);
}
