#version 330 core
// Phong prefiltering of an equirect map by filtered importance sampling, the GPU twin of
// environment._prefilter_compute (same lobe samples and mip levels, passed as uniforms).
// One fragment per output texel: row j of the map is framebuffer row j (no flip), so
// the texel centre is at theta = gl_FragCoord.y / H pi, phi = (x / W - 0.5) 2 pi.
// u_map's mip chain is the 2 x 2 box pyramid of the map (level sizes floor(w / 2^l)),
// wrapping in u and clamped in v, read with textureLod (trilinear = the CPU's blend
// of the two bilinear levels bracketing the sample's level of detail).
#define MAX_SAMPLES 96
uniform sampler2D u_map;
uniform vec2 u_size;                 // output width, height
uniform int u_samples;
uniform vec4 u_lobe[MAX_SAMPLES];    // cos(alpha), sin(alpha), cos(phi), sin(phi)
uniform float u_lod[MAX_SAMPLES];

out vec4 f_color;

const float PI = 3.14159265358979;

void main() {
    float theta = gl_FragCoord.y / u_size.y * PI;
    float phi = (gl_FragCoord.x / u_size.x - 0.5) * 2.0 * PI;
    vec3 r = vec3(sin(theta) * sin(phi), cos(theta), -sin(theta) * cos(phi));
    vec3 helper = abs(r.y) < 0.999 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 t1 = normalize(cross(helper, r));
    vec3 t2 = cross(r, t1);
    vec3 acc = vec3(0.0);
    for (int k = 0; k < u_samples; ++k) {
        vec4 s = u_lobe[k];
        vec3 d = s.x * r + s.y * (s.z * t1 + s.w * t2);
        vec2 uv = vec2(atan(d.x, -d.z) / (2.0 * PI) + 0.5, acos(clamp(d.y, -1.0, 1.0)) / PI);
        acc += textureLod(u_map, uv, u_lod[k]).rgb;
    }
    f_color = vec4(acc / float(u_samples), 1.0);
}
