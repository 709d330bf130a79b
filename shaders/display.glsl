// Display encoding of linear HDR display RGB (included where ENCODE is defined):
// exposure, gamut mapping, the tone map of gonio_fit.colorimetry.tone_map (identity up
// to 0.8, exponential shoulder to 1), the sRGB transfer curve (IEC 61966-2-1; Display P3
// uses it too) and dithering before the 8-bit target. Applied in the shading passes
// themselves, so a displayed frame needs no separate full-screen encoding pass.
//
// Gamut mapping: the twin of gonio_fit.colorimetry.gamut_map per pixel (see
// gonio_fit.viewer.render.gamut, its CPU reference map_pixels, tested against it). In
// the data's CIELAB (u_rgb_to_xyz: the inverse of colorimetry.display_matrix for the
// design's illuminant and observer; u_display_white: the data's white), a colour
// outside in_display_gamut (a component below -GAMUT_TOLERANCE or above
// 1 + GAMUT_TOLERANCE) keeps L* and h_ab and has its chroma scaled by the largest s
// in [0, 1] that is inside (bisection). A highlight (Y > 1) is mapped as m (x / m),
// m its largest component, and left to the tone map.

uniform float u_exposure;
uniform mat3 u_rgb_to_xyz;   // linear display RGB -> XYZ (the data's white: Y = 1)
uniform mat3 u_xyz_to_display;  // its inverse (colorimetry.display_matrix)
uniform vec3 u_display_white;  // XYZ of RGB (1, 1, 1): the data's white

const float KNEE = 0.8;
const int GAMUT_STEPS = 14;
const float GAMUT_TOLERANCE = 1e-3;  // colorimetry.GAMUT_TOLERANCE

vec3 tone_map(vec3 x) {
    x = max(x, 0.0);
    vec3 shoulder = KNEE + (1.0 - KNEE) * (1.0 - exp(-(x - KNEE) / (1.0 - KNEE)));
    return mix(x, shoulder, vec3(greaterThan(x, vec3(KNEE))));
}

vec3 srgb_encode(vec3 x) {
    x = clamp(x, 0.0, 1.0);
    vec3 lo = 12.92 * x;
    vec3 hi = 1.055 * pow(max(x, vec3(0.0031308)), vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, vec3(greaterThan(x, vec3(0.0031308))));
}

float lab_f(float t) {
    const float e = 216.0 / 24389.0;
    return t > e ? pow(t, 1.0 / 3.0) : (24389.0 / 27.0 * t + 16.0) / 116.0;
}

float lab_f_inv(float f) {
    const float d = 6.0 / 29.0;
    return f > d ? f * f * f : 3.0 * d * d * (f - 4.0 / 29.0);
}

vec3 rgb_to_lab(vec3 rgb) {
    vec3 xyz = (u_rgb_to_xyz * rgb) / u_display_white;
    vec3 f = vec3(lab_f(xyz.x), lab_f(xyz.y), lab_f(xyz.z));
    return vec3(116.0 * f.y - 16.0, 500.0 * (f.x - f.y), 200.0 * (f.y - f.z));
}

vec3 lab_to_rgb(vec3 lab) {
    float fy = (lab.x + 16.0) / 116.0;
    vec3 f = vec3(fy + lab.y / 500.0, fy, fy - lab.z / 200.0);
    vec3 xyz = vec3(lab_f_inv(f.x), lab_f_inv(f.y), lab_f_inv(f.z)) * u_display_white;
    return u_xyz_to_display * xyz;
}

bool inside_gamut(vec3 rgb) {
    return min(rgb.r, min(rgb.g, rgb.b)) >= -GAMUT_TOLERANCE
        && max(rgb.r, max(rgb.g, rgb.b)) <= 1.0 + GAMUT_TOLERANCE;
}

// colorimetry.gamut_map of a colour given as display RGB: (L*, s a*, s b*) back to RGB.
vec3 gamut_map_lab(vec3 rgb) {
    vec3 lab = rgb_to_lab(rgb);
    float lo = 0.0, hi = 1.0;  // chroma scale: lo inside, hi not
    for (int k = 0; k < GAMUT_STEPS; ++k) {
        float mid = 0.5 * (lo + hi);
        if (inside_gamut(lab_to_rgb(vec3(lab.x, lab.yz * mid)))) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lab_to_rgb(vec3(lab.x, lab.yz * lo));
}

// The pixel mapped into the gamut; `mapped` says whether it moved.
vec3 gamut_map(vec3 rgb, out bool mapped) {
    float y = (u_rgb_to_xyz * rgb).y / u_display_white.y;
    float m = y > 1.0 ? max(rgb.r, max(rgb.g, rgb.b)) : 1.0;
    vec3 x = rgb / m;
    mapped = y > 0.0 && !inside_gamut(x);
    if (y <= 0.0) {
        return vec3(0.0);
    }
    return mapped ? m * gamut_map_lab(x) : rgb;
}

// Triangular-distributed noise in (-1, 1), fixed per pixel (no frame-to-frame change).
float dither_noise() {
    vec3 h = hash33(uvec3(ivec3(ivec2(gl_FragCoord.xy), 7)));
    return h.x + h.y - 1.0;
}

vec3 display_encode_mapped(vec3 hdr, out bool mapped) {
    vec3 x = gamut_map(hdr * u_exposure, mapped);
    return srgb_encode(tone_map(x)) + dither_noise() / 255.0;
}

vec3 display_encode(vec3 hdr) {
    bool mapped;
    return display_encode_mapped(hdr, mapped);
}
