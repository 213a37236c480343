// Points as screen-aligned quads (6 vertices per instance), coloured by mode.
// Keep in sync with src/render/gpu.rs (DrawUniforms, Palette, ColorMode, packing).

struct DrawUniforms {
    view_proj: mat4x4<f32>,
    viewport: vec2<f32>,
    point_size: f32,
    // 0 rgb, 1 label (prediction), 2 ground truth, 3 error view, 4 ground truth over rgb
    color_mode: u32,
    // 1: instance i draws point order[i] (the LOD subsample); 0: instance i draws point i
    use_order: u32,
    // error view: the class whose TP / FP / FN are shown; 0 = all classes
    highlight: u32,
    _pad0: u32,
    _pad1: u32,
};

struct Palette {
    // rgb in 0..1, a = 0 hides points of that label
    colors: array<vec4<f32>, 256>,
    // error view: correct, wrong, unlabelled ground truth, missed (predicted unlabeled), dimmed
    error_colors: array<vec4<f32>, 8>,
    // x: background label id (0 = none); a background point predicted unlabeled is correct
    background: vec4<u32>,
};

@group(0) @binding(0) var<uniform> u: DrawUniforms;
@group(0) @binding(1) var<uniform> palette: Palette;
@group(1) @binding(2) var<storage, read> positions: array<f32>;
// rgba8 packed, r in the low byte
@group(1) @binding(3) var<storage, read> colors: array<u32>;
// prediction label in the low 16 bits, ground truth in the high 16 bits
@group(1) @binding(4) var<storage, read> labels: array<u32>;
@group(1) @binding(5) var<storage, read> order: array<u32>;

struct VsOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

fn palette_color(label: u32) -> vec4<f32> {
    return palette.colors[min(label, 255u)];
}

fn point_color(idx: u32) -> vec4<f32> {
    let packed = labels[idx];
    let pred = packed & 0xffffu;
    let gt = packed >> 16u;
    switch u.color_mode {
        case 1u: {
            return palette_color(pred);
        }
        case 2u: {
            return palette_color(gt);
        }
        case 3u: {
            let c = u.highlight;
            if c != 0u {
                if gt == c && pred == c {
                    return palette.error_colors[0];
                }
                if gt == c {
                    return palette.error_colors[3];
                }
                if pred == c && gt != 0u {
                    return palette.error_colors[1];
                }
                if pred == c {
                    return palette.error_colors[2];
                }
                return palette.error_colors[4];
            }
            if gt == 0u {
                return palette.error_colors[2];
            }
            if pred == gt || (gt == palette.background.x && pred == 0u) {
                return palette.error_colors[0];
            }
            if pred == 0u {
                return palette.error_colors[3];
            }
            return palette.error_colors[1];
        }
        case 4u: {
            if gt == 0u {
                let hidden = palette_color(0u).a;
                return vec4<f32>(unpack4x8unorm(colors[idx]).rgb, hidden);
            }
            return palette_color(gt);
        }
        default: {
            return vec4<f32>(unpack4x8unorm(colors[idx]).rgb, 1.0);
        }
    }
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> VsOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    var idx = ii;
    if u.use_order != 0u {
        idx = order[ii];
    }
    let p = vec3<f32>(positions[3u * idx], positions[3u * idx + 1u], positions[3u * idx + 2u]);
    let clip = u.view_proj * vec4<f32>(p, 1.0);
    let color = point_color(idx);
    var out: VsOut;
    out.color = color;
    if clip.w <= 0.0 || color.a <= 0.0 {
        // outside the clip volume: the quad is dropped
        out.position = vec4<f32>(0.0, 0.0, -2.0, 1.0);
        return out;
    }
    // half a point (point_size / 2 pixels) in NDC is point_size / viewport
    let offset = corners[vi] * u.point_size / u.viewport * clip.w;
    out.position = vec4<f32>(clip.xy + offset, clip.z, clip.w);
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.color.rgb, 1.0);
}
