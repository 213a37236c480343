// Coloured line segments (camera frustums, camera path), depth-tested with the points.
// Keep in sync with src/render/gpu.rs (LineUniforms, LineVertex).

struct LineUniforms {
    view_proj: mat4x4<f32>,
};

@group(0) @binding(0) var<uniform> u: LineUniforms;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_main(@location(0) position: vec3<f32>, @location(1) color: vec4<f32>) -> VsOut {
    var out: VsOut;
    out.position = u.view_proj * vec4<f32>(position, 1.0);
    out.color = color;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return in.color;
}
