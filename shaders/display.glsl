// Display encoding of linear HDR display RGB (included where ENCODE is defined): exposure,
// the tone map of gonio_fit.colour.tone_map (identity up to 0.8, exponential shoulder
// to 1, negative components clipped) and the sRGB transfer curve (IEC 61966-2-1;
// Display P3 uses it too). Applied in the shading passes themselves, so a displayed
// frame needs no separate full-screen encoding pass and no float target.

uniform float u_exposure;

const float KNEE = 0.8;

vec3 tone_map(vec3 x) {
    x = max(x * u_exposure, 0.0);
    vec3 shoulder = KNEE + (1.0 - KNEE) * (1.0 - exp(-(x - KNEE) / (1.0 - KNEE)));
    return mix(x, shoulder, vec3(greaterThan(x, vec3(KNEE))));
}

vec3 srgb_encode(vec3 x) {
    x = clamp(x, 0.0, 1.0);
    vec3 lo = 12.92 * x;
    vec3 hi = 1.055 * pow(max(x, vec3(0.0031308)), vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, vec3(greaterThan(x, vec3(0.0031308))));
}

vec3 display_encode(vec3 hdr) {
    return srgb_encode(tone_map(hdr));
}
