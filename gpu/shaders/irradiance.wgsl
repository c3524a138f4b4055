// Irradiance into texture space: one invocation per texel of the face (a camera
// pixel), from its depth and normal; the same formulas as native/src/render/lights.rs.

struct Projector {
    pinhole: Pinhole,
    shadow: Pinhole,       // the shadow map's pinhole (same pose)
    colour: vec4<f32>,     // rgb, intensity
    pattern: vec4<f32>,    // kind (0 stripes, 1 line, 2 image), period or width, width or offset, angle (rad)
    extra: vec4<f32>,      // phase_px, reference distance mm, image offset (pixels), shadow layer (-1 none)
}

struct Spot {
    position: vec4<f32>,   // xyz, intensity
    axis: vec4<f32>,       // unit xyz, reference distance mm
    colour: vec4<f32>,     // rgb, unused
    cone: vec4<f32>,       // cone (rad), softness (rad), shadow layer (-1 none), unused
    shadow: Pinhole,
}

struct Params {
    camera: Pinhole,
    ambient: vec4<f32>,
    counts: vec4<u32>,     // projectors, spots, unused, unused
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> projectors: array<Projector>;
@group(0) @binding(2) var<storage, read> spots: array<Spot>;
@group(0) @binding(3) var<storage, read> depth: array<f32>;
@group(0) @binding(4) var<storage, read> normals: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> pattern_pixels: array<vec4<f32>>;
@group(0) @binding(6) var shadow_maps: texture_2d_array<f32>;
@group(0) @binding(7) var<storage, read_write> irradiance: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> stretch: array<vec4<f32>>;

// 1 where the shadow map of `layer` sees `x` first (within a bias of a few map texels).
fn visible(layer: f32, s: Pinhole, x: vec3<f32>, cosine: f32) -> f32 {
    if (layer < 0.0) {
        return 1.0;
    }
    let q = view_from_world(s, x);
    if (q.z <= 0.0) {
        return 0.0;
    }
    let px = floor(project_view(s, q));
    if (px.x < 0.0 || px.y < 0.0 || px.x >= s.size.x || px.y >= s.size.y) {
        return 0.0;
    }
    let stored = textureLoad(shadow_maps, vec2<i32>(px), i32(layer), 0).x;
    let bias = 0.5 + 3.0 * q.z / s.intrinsics.x / max(cosine, 0.1);
    return select(0.0, 1.0, q.z <= stored + bias);
}

fn pattern_value(pr: Projector, px: vec2<f32>) -> vec3<f32> {
    let size = pr.pinhole.size.xy;
    let kind = pr.pattern.x;
    if (kind > 1.5) {
        let i = u32(pr.extra.z) + u32(px.y) * u32(size.x) + u32(px.x);
        return pattern_pixels[i].rgb;
    }
    let c = px + vec2<f32>(0.5) - 0.5 * size;
    let s = c.x * cos(pr.pattern.w) + c.y * sin(pr.pattern.w);
    if (kind < 0.5) {
        let period = pr.pattern.y;
        let t = s - pr.extra.x;
        let m = t - period * floor(t / period);
        return select(vec3<f32>(0.0), pr.colour.rgb, m < pr.pattern.z);
    }
    return select(vec3<f32>(0.0), pr.colour.rgb, abs(s - pr.pattern.z) < 0.5 * pr.pattern.y);
}

fn projector_irradiance(pr: Projector, x: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let q = view_from_world(pr.pinhole, x);
    if (q.z <= 0.0) {
        return vec3<f32>(0.0);
    }
    let px = floor(project_view(pr.pinhole, q));
    if (px.x < 0.0 || px.y < 0.0 || px.x >= pr.pinhole.size.x || px.y >= pr.pinhole.size.y) {
        return vec3<f32>(0.0);
    }
    let to_light = pr.pinhole.position.xyz - x;
    let d = length(to_light);
    let cosine = dot(n, to_light / d);
    if (cosine <= 0.0) {
        return vec3<f32>(0.0);
    }
    let r = pr.extra.y / d;
    let e = pr.colour.w * r * r * cosine * visible(pr.extra.w, pr.shadow, x, cosine);
    return pattern_value(pr, px) * e;
}

fn spot_irradiance(s: Spot, x: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let to_light = s.position.xyz - x;
    let d = length(to_light);
    let l = to_light / d;
    let cosine = dot(n, l);
    if (cosine <= 0.0) {
        return vec3<f32>(0.0);
    }
    let angle = acos(clamp(dot(-l, s.axis.xyz), -1.0, 1.0));
    let cone = s.cone.x;
    let soft = s.cone.y;
    var f = 0.0;
    if (angle <= cone - soft) {
        f = 1.0;
    } else if (angle < cone) {
        let t = (cone - angle) / soft;
        f = t * t * (3.0 - 2.0 * t);
    }
    if (f <= 0.0) {
        return vec3<f32>(0.0);
    }
    let r = s.axis.w / d;
    return s.colour.rgb * (s.position.w * r * r * cosine * f * visible(s.cone.z, s.shadow, x, cosine));
}

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let cam = params.camera;
    let w = u32(cam.size.x);
    let h = u32(cam.size.y);
    if (id.x >= w || id.y >= h) {
        return;
    }
    let t = id.y * w + id.x;
    irradiance[t] = vec4<f32>(0.0);
    stretch[t] = vec4<f32>(0.0);
    let z = depth[t];
    if (!(z > 0.0)) {
        return;
    }
    let pixel = vec2<f32>(f32(id.x) + 0.5, f32(id.y) + 0.5);
    let r = ray(cam, pixel);
    let x = cam.position.xyz + r * (z / dot(r, cam.forward.xyz));
    let n = normals[t].xyz;
    let u0 = ray_on_plane(cam, pixel - vec2<f32>(0.5, 0.0), x, n);
    let u1 = ray_on_plane(cam, pixel + vec2<f32>(0.5, 0.0), x, n);
    let v0 = ray_on_plane(cam, pixel - vec2<f32>(0.0, 0.5), x, n);
    let v1 = ray_on_plane(cam, pixel + vec2<f32>(0.0, 0.5), x, n);
    if (u0.w * u1.w * v0.w * v1.w < 0.5) {
        return;
    }
    stretch[t] = vec4<f32>(length(u1.xyz - u0.xyz), length(v1.xyz - v0.xyz), 1.0, 0.0);
    var e = params.ambient.rgb;
    for (var i = 0u; i < params.counts.x; i++) {
        e += projector_irradiance(projectors[i], x, n);
    }
    for (var i = 0u; i < params.counts.y; i++) {
        e += spot_irradiance(spots[i], x, n);
    }
    irradiance[t] = vec4<f32>(e, 1.0);
}
