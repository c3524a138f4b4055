// Final shading: the face mesh seen from the view, each fragment the texture-space
// exitance at its texture coordinates (bilinear over texels that hold skin), times
// the rig's colour matrix; with an overlay (texture.z = 1), each fragment's nearest
// texel's overlay colour over it by the overlay's opacity.

struct View {
    pinhole: Pinhole,
    colour_rows: array<vec4<f32>, 3>,
    texture: vec4<f32>,    // width, height of the texel grid, overlay on (1) or off (0)
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> exitance: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> stretch: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> overlay: array<vec4<f32>>;

struct ViewOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
}

@vertex
fn vs(@location(0) position: vec3<f32>, @location(1) uv: vec2<f32>) -> ViewOut {
    var out: ViewOut;
    out.clip = clip_of(view.pinhole, position);
    out.uv = uv;
    return out;
}

fn texel(x: i32, y: i32) -> vec4<f32> {
    let w = i32(view.texture.x);
    let h = i32(view.texture.y);
    if (x < 0 || y < 0 || x >= w || y >= h) {
        return vec4<f32>(0.0);
    }
    let t = u32(y * w + x);
    return vec4<f32>(exitance[t].rgb, stretch[t].z);
}

@fragment
fn fs(in: ViewOut) -> @location(0) vec4<f32> {
    let at = in.uv * view.texture.xy - vec2<f32>(0.5);
    let base = floor(at);
    let f = at - base;
    let x = i32(base.x);
    let y = i32(base.y);
    var acc = vec3<f32>(0.0);
    var norm = 0.0;
    let corners = array<vec3<f32>, 4>(
        vec3<f32>(0.0, 0.0, (1.0 - f.x) * (1.0 - f.y)),
        vec3<f32>(1.0, 0.0, f.x * (1.0 - f.y)),
        vec3<f32>(0.0, 1.0, (1.0 - f.x) * f.y),
        vec3<f32>(1.0, 1.0, f.x * f.y),
    );
    for (var i = 0; i < 4; i++) {
        let c = corners[i];
        let s = texel(x + i32(c.x), y + i32(c.y));
        acc += c.z * s.w * s.rgb;
        norm += c.z * s.w;
    }
    let rgb = select(vec3<f32>(0.0), acc / norm, norm > 1e-6);
    var out = vec3<f32>(dot(view.colour_rows[0].xyz, rgb), dot(view.colour_rows[1].xyz, rgb), dot(view.colour_rows[2].xyz, rgb));
    if (view.texture.z > 0.5) {
        let size = vec2<i32>(view.texture.xy);
        let nearest = clamp(vec2<i32>(floor(in.uv * view.texture.xy)), vec2<i32>(0), size - vec2<i32>(1));
        let o = overlay[u32(nearest.y * size.x + nearest.x)];
        out = mix(out, o.rgb, o.a);
    }
    return vec4<f32>(out, 1.0);
}
