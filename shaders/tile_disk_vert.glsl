#version 330 core
// The sphere's silhouette disk in a tile (gonio_fit.viewer.render.tiles), drawn into
// the depth buffer before the tile's shading pass so that llvmpipe's early depth test
// skips the pixel groups the sphere does not reach: a fan of u_sides triangles
// (3 u_sides vertices, no vertex buffer) around the tile's centre, a polygon
// circumscribing the ellipse of NDC radii u_radius, at window depth 0.
uniform vec2 u_radius;
uniform int u_sides;

void main() {
    int corner = gl_VertexID % 3;
    float a = 6.283185307179586 * float(gl_VertexID / 3 + corner - 1) / float(u_sides);
    vec2 p = corner == 0 ? vec2(0.0)
                         : u_radius / cos(3.141592653589793 / float(u_sides)) * vec2(cos(a), sin(a));
    gl_Position = vec4(p, -1.0, 1.0);
}
