#version 330 core
// A Variations tile of the sphere without a mesh (gonio_fit.viewer.render.tiles): drawn
// as a full-screen triangle per tile (fullscreen_vert.glsl) and appended to
// scene_frag.glsl, whose main is renamed scene_main and whose inputs (v_world,
// v_normal, v_material) become plain globals set here. Per pixel the camera ray meets
// the sphere of radius u_sphere_radius at the origin analytically: position and
// normal exact, no tessellation. The silhouette is anti-aliased from the ray's
// distance to the sphere's edge (edge = |q| - r, q the ray's closest point to the
// centre), measured in pixels with its screen derivatives: coverage = a box filter
// of the edge (0.5 - edge / |grad edge|), no multisampling, no resolve. Covered
// pixels are shaded once by scene_main (the frame's lights, coat, flakes and display
// encoding) and mixed over the cached background by their coverage, as a resolve of
// display-encoded samples mixes them; pixels the sphere misses only read the
// background. Partly covered pixels whose centre lies beyond the edge are shaded at
// the edge point nearest their ray.

in vec2 v_ndc;
uniform mat4 u_inv_view_proj;
uniform float u_sphere_radius;
uniform sampler2D u_tile_background;
uniform bool u_has_background;
uniform int u_tile_x;  // the tile's first pixel column in the row of tiles

void main() {
    vec4 near = u_inv_view_proj * vec4(v_ndc, -1.0, 1.0);
    vec4 far = u_inv_view_proj * vec4(v_ndc, 1.0, 1.0);
    vec3 origin = near.xyz / near.w;
    vec3 dir = normalize(far.xyz / far.w - origin);
    vec3 q = origin - dot(origin, dir) * dir;  // the ray's closest point to the centre
    float rq = length(q);
    float edge = rq - u_sphere_radius;
    float width = length(vec2(dFdx(edge), dFdy(edge)));
    float coverage = clamp(0.5 - edge / max(width, 1e-12), 0.0, 1.0);
    vec3 background = u_has_background
        ? texelFetch(u_tile_background, ivec2(gl_FragCoord.xy) - ivec2(u_tile_x, 0), 0).rgb
        : vec3(0.0);
    if (coverage <= 0.0) {
        f_color = vec4(background, 1.0);
        return;
    }
    vec3 n;
    if (edge < 0.0) {
        float h = sqrt(max(u_sphere_radius * u_sphere_radius - rq * rq, 0.0));
        n = (q - h * dir) / u_sphere_radius;
    } else {
        // beyond the edge: the edge point, its normal turned a hair towards the eye
        n = normalize(q / rq - 1e-4 * dir);
    }
    v_world = u_sphere_radius * n;
    v_normal = n;
    v_material = 0;
    scene_main();
    f_color = vec4(mix(background, f_color.rgb, coverage), 1.0);
}
