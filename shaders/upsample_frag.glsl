#version 330 core
// A preview frame (SceneSettings.preview) brought to the output size: the object drawn
// at reduced resolution into a target cleared to transparent black (so its colour is
// premultiplied by coverage), read with bilinear filtering, over the full-resolution
// cached background (one texel per pixel). Coverage interpolated bilinearly softens
// the silhouette instead of leaving the reduced resolution's stair steps.
uniform sampler2D u_object;
uniform sampler2D u_background;
uniform bool u_has_background;
uniform vec2 u_size;  // the output size in pixels
out vec4 f_color;

void main() {
    vec4 object = texture(u_object, gl_FragCoord.xy / u_size);
    vec3 background = u_has_background
        ? texelFetch(u_background, ivec2(gl_FragCoord.xy), 0).rgb : vec3(0.0);
    f_color = vec4(object.rgb + (1.0 - object.a) * background, 1.0);
}
