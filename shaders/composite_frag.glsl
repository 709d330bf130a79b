#version 330 core
// Behind the object: the cached background texture, one texel per pixel, drawn after
// the object on the far plane (depth test LEQUAL), so it shades only the samples the
// object left empty and the multisampled silhouettes blend object and background.
// Repeated across a row of tiles (Scene.render_tiles) wider than the texture.
uniform sampler2D u_background;
out vec4 f_color;

void main() {
    ivec2 size = textureSize(u_background, 0);
    f_color = texelFetch(u_background, ivec2(gl_FragCoord.xy) % size, 0);
}
