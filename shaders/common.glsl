// Shared functions of the metallic reflection model (Shimizu, Meyer & Wingard 2.2, 4;
// Westlund & Meyer 2001). Included by the scene and background shaders.

const float PI = 3.14159265358979323846;

// Paper eq. 4: the aspecular angle (degrees) between the view direction V and the
// mirror direction of the light L about the normal N (all unit, pointing away from
// the surface).
float aspecular_deg(vec3 N, vec3 L, vec3 V) {
    vec3 mirror = reflect(-L, N);
    return degrees(acos(clamp(dot(mirror, V), -1.0, 1.0)));
}

// Unpolarised Fresnel reflectance of a dielectric of index n from air (Born & Wolf);
// the same formula as gonio_fit.gloss.fresnel.
float fresnel_dielectric(float cos_i, float n) {
    float c = clamp(cos_i, 0.0, 1.0);
    float ct = sqrt(max(1.0 - (1.0 - c * c) / (n * n), 0.0));
    float rs = (c - n * ct) / (c + n * ct);
    float rp = (ct - n * c) / (ct + n * c);
    return 0.5 * (rs * rs + rp * rp);
}

// Exact per-pixel subsurface colour: the clamped quadratics (paper eqs. 1-3) in CIELAB,
// converted to linear display RGB with the matrix of gonio_fit.colour.display_matrix.
// u_control: columns (face, flop, theta_c) per row L, a, b -> passed as three vec3.
uniform vec3 u_face_lab;
uniform vec3 u_flop_lab;
uniform vec3 u_theta_c;
uniform vec3 u_white_xyz;
uniform mat3 u_xyz_to_rgb;

vec3 lab_curve(float theta) {
    vec3 lab;
    for (int i = 0; i < 3; ++i) {
        float tc = u_theta_c[i];
        if (tc <= 0.0) {
            lab[i] = u_flop_lab[i];
        } else {
            float s = max(0.0, 1.0 - abs(theta) / tc);
            lab[i] = u_flop_lab[i] + (u_face_lab[i] - u_flop_lab[i]) * s * s;
        }
    }
    return lab;
}

vec3 lab_to_linear_rgb(vec3 lab) {
    float fy = (lab.x + 16.0) / 116.0;
    vec3 f = vec3(fy + lab.y / 500.0, fy, fy - lab.z / 200.0);
    const float delta = 6.0 / 29.0;
    vec3 t;
    for (int i = 0; i < 3; ++i) {
        t[i] = f[i] > delta ? f[i] * f[i] * f[i] : 3.0 * delta * delta * (f[i] - 4.0 / 29.0);
    }
    return u_xyz_to_rgb * (t * u_white_xyz);
}

vec3 subsurface_exact(float theta) {
    return lab_to_linear_rgb(lab_curve(theta));
}

// The baked curve (defined for the LUT evaluation): LUT_SIZE linear display RGB values,
// value i at sin(theta / 2) = i / (LUT_SIZE - 1) (gonio_fit.viewer.render.lut), read
// with the cosine of the aspecular angle, cos theta = R_V . L (R_V the mirror of the view
// direction): s = sqrt((1 - cos theta) / 2), one square root per light instead of an
// arccosine. A uniform array rather than a texture: on llvmpipe two indexed loads cost
// less than a filtered texture fetch, and the interpolation weight is exact (texture
// filtering quantises it to 8 bits).
#ifdef LUT_SIZE
uniform vec3 u_lut[LUT_SIZE];

vec3 subsurface_lut_cos(float cos_theta) {
    float x = sqrt(clamp(0.5 - 0.5 * cos_theta, 0.0, 1.0)) * float(LUT_SIZE - 1);
    int i = min(int(x), LUT_SIZE - 2);
    return mix(u_lut[i], u_lut[i + 1], x - float(i));
}
#endif

// The subsurface colour (linear display RGB) at the cosine of the aspecular angle: the
// baked curve where LUT_SIZE is defined, else the exact curve.
vec3 subsurface_cos(float cos_theta) {
#ifdef LUT_SIZE
    return subsurface_lut_cos(cos_theta);
#else
    return subsurface_exact(degrees(acos(clamp(cos_theta, -1.0, 1.0))));
#endif
}

// Octahedral map of the unit sphere onto [0, 1]^2 (Engelhardt & Dachsbacher 2008;
// Cigolle et al. 2014, "A survey of efficient representations for independent unit
// vectors"): the upper half (z >= 0) in the inner diamond, the lower half folded
// into the corners. gonio_fit.viewer.render.envmap has the numpy twin.
vec2 sign_not_zero(vec2 p) {
    return vec2(p.x >= 0.0 ? 1.0 : -1.0, p.y >= 0.0 ? 1.0 : -1.0);
}

vec2 oct_encode(vec3 d) {
    vec2 p = d.xy / (abs(d.x) + abs(d.y) + abs(d.z));
    if (d.z < 0.0) {
        p = (1.0 - abs(p.yx)) * sign_not_zero(p);
    }
    return 0.5 * p + 0.5;
}

vec3 oct_decode(vec2 uv) {
    vec2 p = 2.0 * uv - 1.0;
    vec3 d = vec3(p, 1.0 - abs(p.x) - abs(p.y));
    if (d.z < 0.0) {
        d.xy = (1.0 - abs(d.yx)) * sign_not_zero(d.xy);
    }
    return normalize(d);
}

// Equirectangular lookup (convention of gonio_fit.viewer.render.environment): y up, centre along -z.
vec2 equirect_uv(vec3 d) {
    float u = atan(d.x, -d.z) / (2.0 * PI) + 0.5;
    float v = acos(clamp(d.y, -1.0, 1.0)) / PI;
    return vec2(u, v);
}

// A hash of three integers to three floats in [0, 1) (pcg3d; Jarzynski & Olano 2020,
// "Hash functions for GPU rendering"): the flakes' random numbers, fixed per cell.
vec3 hash33(uvec3 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    return vec3(v) * (1.0 / 4294967296.0);
}
