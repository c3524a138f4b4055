// The projector's pattern, pixel for pixel: one byte per projector pixel (0 dark,
// 255 lit), shown in white or in one primary (`tint`). The window is the projector's
// size, so fragment (x, y) is projector pixel (x, y).

struct Tint {
    rgb: vec4<f32>,
}

@group(0) @binding(0) var pattern: texture_2d<f32>;
@group(0) @binding(1) var<uniform> tint: Tint;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    // One triangle over the whole target.
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(xy * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let size = vec2<i32>(textureDimensions(pattern));
    let xy = min(vec2<i32>(p.xy), size - 1);
    let v = textureLoad(pattern, xy, 0).r;
    return vec4<f32>(v * tint.rgb.rgb, 1.0);
}
