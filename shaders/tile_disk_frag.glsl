#version 330 core
// Depth only (tile_disk_vert.glsl): the colour mask is off while the disk is drawn.
void main() {
}
