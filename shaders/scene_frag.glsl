#version 330 core
// Scene fragment shader: the metallic reflection model per pixel (Westlund & Meyer
// 2001 as in Shimizu, Meyer & Wingard 2.2 and 4), written to a linear HDR target, or
// display-encoded (gamut map, tone map, sRGB curve, dither: display.glsl) with ENCODE.
//
//   L = sum over lights l of c(theta_l) E_l max(N.L_l, 0)       (subsurface, eq. 4 per light)
//     + ambient * flop_rgb (u_ambient_rgb)
//     + weight * F(N.V) * (E (n'+1)/(2 pi) max(L.R, 0)^n' + env_n(R))   (first surface)
//     + flakes (FLAKES: metallic sparkle under the coat)
//
// Lights: the key light (u_light_dir, E = u_light_scale) and ENV_LIGHTS directional
// lights extracted from the environment by median cut (gonio_fit.viewer.render.lights),
// so the booth's strips and any HDR light the goniochromatic colour, each from its own
// aspecular angle. theta_l comes from cos theta_l = R_V . L_l (R_V: the mirror of the
// view direction): one dot product and a LUT read per light (common.glsl). With
// ENV_MAP the sum over the environment's lights is read from a map baked once per
// design, environment and camera (envmap_frag.glsl): three texture reads at R_V
// instead of ENV_LIGHTS LUT reads. EXACT evaluates the curve exactly instead;
// PER_VERTEX is the paper's per-vertex key light.
// env_n: the environment prefiltered with the normalised Phong lobe D_n: one map (the
// two ladder levels blended exactly on the CPU once per gloss change), or with ENV_PAIR
// two maps blended here. NO_COAT (gloss 0) drops the first surface.
//
// Materials (v_material): 0 paint; others (the car's glass, tyres, rims) a grey albedo
// lit by the same lights and a coat of their own weight, u_material_albedo/_coat.
//
// Area light (a uniform disk of angular radius rho around L), modelled with what is
// uniform over the frame, on the CPU: the LUT texel holds the disk average of the curve,
// u_light_scale = E (1 + cos rho) / 2 the disk average of N . L_k / N . L, and the lobe
// is widened to n' = 1 / (1/n + rho^2 / 4). EXACT keeps a per-pixel disk quadrature as
// the reference: the centre (weight 1/4) and six points at radius sqrt(2/3) rho.

#ifndef ENV_LIGHTS
#define ENV_LIGHTS 0
#endif

#include "common.glsl"
#ifdef ENCODE
#include "display.glsl"
#endif

#ifdef DEFERRED
// The second pass of a deferred frame (Scene.draw of a preview): a full-screen
// triangle reading what the geometry pass (gbuffer_frag.glsl) left per pixel, the
// interpolated position and normal (float32, the same values the varyings carry) and
// the material + 1 (0: no surface, nothing drawn). Each covered pixel is shaded once,
// whatever the mesh's overdraw and triangle size.
uniform sampler2D u_gbuffer_position;
uniform sampler2D u_gbuffer_normal;
#else
in vec3 v_world;
in vec3 v_normal;
flat in int v_material;
#endif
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
uniform vec3 u_material_albedo[4];
uniform float u_material_coat[4];
uniform float u_env_intensity;
#if ENV_LIGHTS > 0
uniform vec3 u_env_light_dir[ENV_LIGHTS];
uniform vec3 u_env_light_rgb[ENV_LIGHTS];
#endif
#ifdef ENV_MAP
uniform mat3 u_map_to_local;  // world -> the environment map's frame (envmap_frag.glsl)
uniform vec3 u_map_view;      // V0, the view direction the map was made for
uniform sampler2D u_map_gx;
uniform sampler2D u_map_gy;
uniform sampler2D u_map_gz;
uniform sampler2D u_map_irradiance;
#endif
#ifndef NO_COAT
uniform float u_light_spec;
uniform float u_exponent_eff;
uniform float u_weight;
uniform float u_coat_index;
uniform sampler2D u_env;
#ifdef ENV_PAIR
uniform sampler2D u_env_hi;
uniform float u_env_mix;
#endif
#endif
#ifdef FLAKES
uniform vec4 u_flakes;         // cells per unit length, radius (cell fraction), tilt, intensity
uniform float u_flake_density; // fraction of cells that hold a flake
uniform vec3 u_flake_tint;
uniform float u_flake_key;      // key light: E (n_f + 1) / (2 pi)
uniform float u_flake_exponent; // n_f: the lobe of a mirror flake seeing the key light's disk
uniform sampler2D u_env_sharp;  // the unfiltered environment
#endif

out vec4 f_color;

#ifdef FLAKES
// Metallic flakes fixed in object space: one candidate per cubic cell of side
// 1 / u_flakes.x, present with probability u_flake_density, a ball of radius
// u_flakes.y cells around a random centre, its normal tilted from N by a random
// offset of up to u_flakes.z (tangent). A flake mirrors the environment and the key
// light along its own normal: sparkle where that reflection meets a bright light.
vec3 flake_glint(vec3 p, vec3 N, vec3 V) {
    vec3 q = p * u_flakes.x;
    ivec3 cell = ivec3(floor(q));
    uvec3 key = uvec3(cell + 65536);
    vec3 h = hash33(key);
    vec3 g = hash33(key ^ uvec3(0x9E3779B9u, 0x85EBCA6Bu, 0xC2B2AE35u));
    float r = u_flakes.y;
    if (g.x >= u_flake_density || distance(q, vec3(cell) + r + (1.0 - 2.0 * r) * h) > r) {
        return vec3(0.0);
    }
    vec3 t1 = normalize(abs(N.y) < 0.99 ? cross(N, vec3(0.0, 1.0, 0.0))
                                        : cross(N, vec3(1.0, 0.0, 0.0)));
    vec3 t2 = cross(N, t1);
    vec2 tilt = (g.yz * 2.0 - 1.0) * u_flakes.z;
    vec3 Nf = normalize(N + tilt.x * t1 + tilt.y * t2);
    vec3 R = reflect(-V, Nf);
    vec3 glint = textureLod(u_env_sharp, equirect_uv(R), 0.0).rgb * u_env_intensity;
    glint += vec3(u_flake_key * pow(max(dot(R, u_light_dir), 0.0), u_flake_exponent)
                  * step(0.0, dot(Nf, u_light_dir)));
    return u_flakes.w * u_flake_tint * glint;
}
#endif

void main() {
#ifdef DEFERRED
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 g_position = texelFetch(u_gbuffer_position, texel, 0);
    if (g_position.w < 0.5) {
        discard;  // no surface: the cleared (transparent) pixel stays
    }
    vec3 world = g_position.xyz;
    vec3 N = normalize(texelFetch(u_gbuffer_normal, texel, 0).xyz);
    int material = int(g_position.w + 0.5) - 1;
#else
    vec3 world = v_world;
    vec3 N = normalize(v_normal);
    int material = v_material;
#endif
    vec3 V = u_orthographic ? -u_view_forward : normalize(u_camera_pos - world);
    if (dot(N, V) < 0.0) {
        N = -N;  // open meshes (panels) seen from behind
    }
    vec3 L = u_light_dir;
    vec3 RV = reflect(-V, N);
    bool paint = material == 0;
    vec3 sub;
    if (paint) {
#if defined(PER_VERTEX)
        sub = v_subsurface;
#elif defined(EXACT)
        if (u_light_radius > 0.0) {
            vec3 t1 = normalize(abs(L.y) < 0.99 ? cross(L, vec3(0.0, 1.0, 0.0))
                                                : cross(L, vec3(1.0, 0.0, 0.0)));
            vec3 t2 = cross(L, t1);
            sub = 0.25 * subsurface_cos(dot(RV, L)) * max(dot(N, L), 0.0);
            float r = tan(u_light_radius * 0.816496580927726);
            for (int k = 0; k < 6; ++k) {
                float a = float(k) * PI / 3.0;
                vec3 Lk = normalize(L + r * (cos(a) * t1 + sin(a) * t2));
                sub += 0.125 * subsurface_cos(dot(RV, Lk)) * max(dot(N, Lk), 0.0);
            }
        } else {
            sub = subsurface_cos(dot(RV, L)) * max(dot(N, L), 0.0);
        }
#else
        sub = subsurface_cos(dot(RV, L)) * max(dot(N, L), 0.0);
#endif
        sub *= u_light_scale;
#if defined(ENV_MAP)
        vec2 map_uv = oct_encode(u_map_to_local * RV);
        vec4 gx = textureLod(u_map_gx, map_uv, 0.0);
        vec4 gy = textureLod(u_map_gy, map_uv, 0.0);
        vec4 gz = textureLod(u_map_gz, map_uv, 0.0);
        vec3 h = RV + u_map_view;
        float agree = dot(N, h) * inversesqrt(max(dot(h, h), 1e-12));  // N . N0(R_V)
        vec3 irradiance = textureLod(u_map_irradiance, oct_encode(u_map_to_local * N), 0.0).rgb;
        sub += mix(vec3(gx.a, gy.a, gz.a) * irradiance,
                   gx.rgb * N.x + gy.rgb * N.y + gz.rgb * N.z, smoothstep(0.9, 0.98, agree));
#elif ENV_LIGHTS > 0
        for (int k = 0; k < ENV_LIGHTS; ++k) {
            float c = dot(N, u_env_light_dir[k]);
            if (c > 0.0) {
                sub += subsurface_cos(dot(RV, u_env_light_dir[k])) * u_env_light_rgb[k] * c;
            }
        }
#endif
        sub += u_ambient_rgb;
    } else {
        vec3 irradiance = vec3(u_light_scale * max(dot(N, L), 0.0));
#if defined(ENV_MAP)
        irradiance += textureLod(u_map_irradiance, oct_encode(u_map_to_local * N), 0.0).rgb;
#elif ENV_LIGHTS > 0
        for (int k = 0; k < ENV_LIGHTS; ++k) {
            irradiance += u_env_light_rgb[k] * max(dot(N, u_env_light_dir[k]), 0.0);
        }
#endif
        sub = u_material_albedo[material] * irradiance;
    }
    vec3 radiance = sub;

#ifndef NO_COAT
    float weight = paint ? u_weight : u_material_coat[material];
    float light_spec = u_light_spec * pow(max(dot(L, RV), 0.0), u_exponent_eff)
        * step(0.0, dot(N, L));
    vec2 uv = equirect_uv(RV);
#ifdef ENV_PAIR
    vec3 env = mix(textureLod(u_env, uv, 0.0).rgb, textureLod(u_env_hi, uv, 0.0).rgb,
                   u_env_mix) * u_env_intensity;
#else
    vec3 env = textureLod(u_env, uv, 0.0).rgb * u_env_intensity;
#endif
    float F = fresnel_dielectric(dot(N, V), u_coat_index);
    radiance += weight * F * (vec3(light_spec) + env);
#endif
#ifdef FLAKES
    if (paint) {
        radiance += flake_glint(world, N, V);
    }
#endif

#ifdef ENCODE
    bool mapped;
    vec3 encoded = display_encode_mapped(radiance, mapped);
    if (u_debug_gamut && mapped) {
        // Pixels the gamut mapping moved: magenta / image stripes (one gamut test).
        float stripe = step(0.5, fract((gl_FragCoord.x + gl_FragCoord.y) / 8.0));
        encoded = mix(encoded, vec3(1.0, 0.0, 1.0), stripe);
    }
    f_color = vec4(encoded, 1.0);
#else
    f_color = vec4(radiance, 1.0);
#endif
}
