// Shadow maps: the face mesh seen from a light, storing view depth (mm).

@group(0) @binding(0) var<uniform> light: Pinhole;

struct ShadowOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) depth_mm: f32,
}

@vertex
fn vs(@location(0) position: vec3<f32>) -> ShadowOut {
    var out: ShadowOut;
    out.clip = clip_of(light, position);
    out.depth_mm = view_from_world(light, position).z;
    return out;
}

@fragment
fn fs(in: ShadowOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.depth_mm, 0.0, 0.0, 0.0);
}
