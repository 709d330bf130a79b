#version 330 core
// The geometry pass of a deferred frame (Scene.draw of a preview): per pixel the
// interpolated world position and normal and the material + 1 (0 where nothing is
// drawn), read back by scene_frag.glsl with DEFERRED, which shades each covered pixel
// once. This pass is cheap however many triangles and partly covered pixel blocks
// the mesh makes llvmpipe run it for.
in vec3 v_world;
in vec3 v_normal;
flat in int v_material;

layout(location = 0) out vec4 g_position;
layout(location = 1) out vec4 g_normal;

void main() {
    g_position = vec4(v_world, float(v_material + 1));
    g_normal = vec4(v_normal, 0.0);
}
