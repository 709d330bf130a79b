#version 330 core
// The environment-lit subsurface map (gonio_fit.viewer.render.envmap): the per-light
// sum of scene_frag.glsl taken out of the per-pixel cost. One texel per direction d of
// an octahedral map (in the frame u_map_frame, whose third column is V0, the view
// direction at the object's centre), four outputs:
//
//   G(d) = sum over lights k with N0(d) . L_k > 0 of c(d . L_k) E_k L_k^T     (3 x 3)
//   I(d) = sum over lights k of E_k max(d . L_k, 0)                        (irradiance)
//
// N0(d) = normalize(d + V0): the normal that mirrors V0 into d. A pixel with normal N,
// view V and mirrored view R_V reads G at d = R_V and takes G(R_V) N, which is
//   sum_k c(theta_k) E_k (N . L_k)
// exactly (the aspecular angle depends on R_V alone, N enters linearly), except for
// lights whose horizon test N . L_k > 0 differs from the one with N0(R_V): lights
// within the angle between N and N0 (half the angle between V and V0) of the pixel's
// horizon, where N . L_k is small. Where N and N0 differ much (grazing views, where
// R_V + V0 no longer tells N, and pixel centres beyond a silhouette) the pixel uses
// C(R_V) I(N) instead, C(d) = G(d) N0 / I(N0) the map's colour per unit irradiance
// (stored in the alpha channels of G): the light's colour mix of N0 with the
// irradiance of N, exact on a colour that does not change with angle. Non-paint
// materials read I at d = N.

#include "common.glsl"

uniform vec3 u_env_light_dir[ENV_LIGHTS];
uniform vec3 u_env_light_rgb[ENV_LIGHTS];
uniform mat3 u_map_frame;  // local map direction -> world; column 2 is V0
uniform float u_map_size;

layout(location = 0) out vec4 f_gx;
layout(location = 1) out vec4 f_gy;
layout(location = 2) out vec4 f_gz;
layout(location = 3) out vec4 f_irradiance;

void main() {
    vec3 d = u_map_frame * oct_decode(gl_FragCoord.xy / u_map_size);
    vec3 h = d + u_map_frame[2];
    vec3 n0 = dot(h, h) > 1e-8 ? normalize(h) : d;
    vec3 gx = vec3(0.0), gy = vec3(0.0), gz = vec3(0.0), irradiance = vec3(0.0);
    vec3 irradiance_n0 = vec3(0.0);
    for (int k = 0; k < ENV_LIGHTS; ++k) {
        vec3 l = u_env_light_dir[k];
        vec3 e = u_env_light_rgb[k];
        irradiance += e * max(dot(d, l), 0.0);
        float c0 = dot(n0, l);
        if (c0 > 0.0) {
            irradiance_n0 += e * c0;
            vec3 c = subsurface_cos(dot(d, l)) * e;
            gx += c * l.x;
            gy += c * l.y;
            gz += c * l.z;
        }
    }
    vec3 colour = (gx * n0.x + gy * n0.y + gz * n0.z) / max(irradiance_n0, vec3(1e-12));
    f_gx = vec4(gx, colour.r);
    f_gy = vec4(gy, colour.g);
    f_gz = vec4(gz, colour.b);
    f_irradiance = vec4(irradiance, 1.0);
}
