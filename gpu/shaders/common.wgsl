// Shared by every pass: the camera model of dipolar-core (shared/src/camera.rs) in f32,
// for ideal pinholes (the GPU's `Pinhole`, converted from the core's by `From`).
// Camera space: x right, y down, z forward; pixel (u, v) covers [u, u+1) x [v, v+1).

struct Pinhole {
    right: vec4<f32>,      // world_from_view columns (xyz)
    down: vec4<f32>,
    forward: vec4<f32>,
    position: vec4<f32>,   // xyz, mm
    intrinsics: vec4<f32>, // focal_px, centre_px.x, centre_px.y, unused
    size: vec4<f32>,       // width, height, near_mm, far_mm
}

fn view_from_world(p: Pinhole, x: vec3<f32>) -> vec3<f32> {
    let d = x - p.position.xyz;
    return vec3<f32>(dot(d, p.right.xyz), dot(d, p.down.xyz), dot(d, p.forward.xyz));
}

fn project_view(p: Pinhole, q: vec3<f32>) -> vec2<f32> {
    return p.intrinsics.yz + p.intrinsics.x * q.xy / q.z;
}

// Unit world direction of the ray through continuous pixel coordinates.
fn ray(p: Pinhole, pixel: vec2<f32>) -> vec3<f32> {
    let d = (pixel - p.intrinsics.yz) / p.intrinsics.x;
    return normalize(p.right.xyz * d.x + p.down.xyz * d.y + p.forward.xyz);
}

// Where the ray through `pixel` meets the plane through `point` with `normal`
// (w = 1), or w = 0 when it runs parallel to it or meets it behind the pinhole.
fn ray_on_plane(p: Pinhole, pixel: vec2<f32>, point: vec3<f32>, normal: vec3<f32>) -> vec4<f32> {
    let r = ray(p, pixel);
    let denom = dot(r, normal);
    if (abs(denom) < 1e-6) {
        return vec4<f32>(0.0);
    }
    let t = dot(point - p.position.xyz, normal) / denom;
    if (!(t > 0.0)) {
        return vec4<f32>(0.0);
    }
    return vec4<f32>(p.position.xyz + r * t, 1.0);
}

// Clip coordinates of a world point seen by `p` (depth linear between near and far).
fn clip_of(p: Pinhole, x: vec3<f32>) -> vec4<f32> {
    let q = view_from_world(p, x);
    let px = p.intrinsics.yz + p.intrinsics.x * q.xy / max(q.z, 1e-6);
    let ndc = vec2<f32>(px.x / p.size.x * 2.0 - 1.0, 1.0 - px.y / p.size.y * 2.0);
    let z = (q.z - p.size.z) / (p.size.w - p.size.z);
    return vec4<f32>(ndc * q.z, z * q.z, q.z);
}
