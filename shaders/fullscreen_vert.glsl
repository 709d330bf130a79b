#version 330 core
// A full-screen triangle (no vertex buffer): gl_VertexID 0, 1, 2, on the far plane
// (window depth 1).
//
// v_ray: the camera ray through the pixel (world space, not normalised). For a
// pinhole camera far(p) - near(p) = (f - n) * dir(p) with dir linear in the NDC
// position p, so interpolating it across the triangle is exact; orthographic
// cameras use the constant forward direction.
uniform mat4 u_inv_view_proj;
uniform vec3 u_view_forward;
uniform bool u_orthographic;

out vec2 v_ndc;
out vec3 v_ray;

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
    v_ndc = p;
    if (u_orthographic) {
        v_ray = u_view_forward;
    } else {
        vec4 near = u_inv_view_proj * vec4(p, -1.0, 1.0);
        vec4 far = u_inv_view_proj * vec4(p, 1.0, 1.0);
        v_ray = far.xyz / far.w - near.xyz / near.w;
    }
    gl_Position = vec4(p, 1.0, 1.0);
}
