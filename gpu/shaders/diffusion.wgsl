// The sum-of-Gaussians diffusion in texture space (d'Eon and Luebke 2007; docs/method.md
// section 7): each Gaussian j of the basis blurs the irradiance in two separable
// passes; the v pass adds w_j (per texel and channel, from the core's SogTable) times
// the result to the exitance. The kernel's width in texels comes from the texel's own
// size in mm along the pass (stretch correction). Irradiance is constant over a texel
// (as in the CPU reference, which integrates over texel patches), so a neighbour's
// weight is the Gaussian's integral over its texel (erf differences) while the kernel
// is resolved texel by texel; wider kernels are sampled every `step` texels.

struct Blur {
    size: vec4<u32>,   // width, height, axis (0: u, 1: v), gaussian j
    sigma: vec4<f32>,  // sigma_mm of this step, max taps, gaussians n, accumulate (1 on the v pass)
}

@group(0) @binding(0) var<uniform> blur: Blur;
@group(0) @binding(1) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> stretch: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec4<f32>>;
// weights[(t * 3 + c) * (n + 1) + j]: w_j, and Rd_total at j = n.
@group(0) @binding(4) var<storage, read> weights: array<f32>;
@group(0) @binding(5) var<storage, read_write> exitance: array<vec4<f32>>;

fn fetch(x: i32, y: i32) -> vec3<f32> {
    let w = i32(blur.size.x);
    let h = i32(blur.size.y);
    if (x < 0 || y < 0 || x >= w || y >= h) {
        return vec3<f32>(0.0);
    }
    return src[u32(y * w + x)].rgb;
}

fn weight(t: u32, c: u32, j: u32) -> f32 {
    let n = u32(blur.sigma.z);
    return weights[(t * 3u + c) * (n + 1u) + j];
}

// erf, Abramowitz and Stegun 7.1.26 (|error| < 1.5e-7).
fn erf(x: f32) -> f32 {
    let t = 1.0 / (1.0 + 0.3275911 * abs(x));
    let poly = ((((1.061405429 * t - 1.453152027) * t + 1.421413741) * t - 0.284496736) * t + 0.254829592) * t;
    return sign(x) * (1.0 - poly * exp(-x * x));
}

@compute @workgroup_size(8, 8, 1)
fn blur_pass(@builtin(global_invocation_id) id: vec3<u32>) {
    let w = blur.size.x;
    if (id.x >= w || id.y >= blur.size.y) {
        return;
    }
    let t = id.y * w + id.x;
    let s = stretch[t];
    if (s.z < 0.5) {
        dst[t] = vec4<f32>(0.0);
        return;
    }
    let axis = blur.size.z;
    let mm = select(s.y, s.x, axis == 0u);
    let sigma_px = blur.sigma.x / max(mm, 1e-6);
    var result = src[t].rgb;
    if (sigma_px > 0.1) {
        let reach = 3.0 * sigma_px + 0.5;
        let half_max = floor((blur.sigma.y - 1.0) * 0.5);
        let half = min(ceil(reach), half_max);
        let step = max(reach / half, 1.0);
        let scale = 1.0 / (sigma_px * sqrt(2.0));
        var acc = vec3<f32>(0.0);
        var norm = 0.0;
        let dir = select(vec2<f32>(0.0, 1.0), vec2<f32>(1.0, 0.0), axis == 0u);
        let here = vec2<f32>(f32(id.x), f32(id.y));
        for (var i = -half; i <= half; i += 1.0) {
            let offset = i * step;
            var k = exp(-offset * offset / (2.0 * sigma_px * sigma_px));
            if (step == 1.0) {
                k = 0.5 * (erf((offset + 0.5) * scale) - erf((offset - 0.5) * scale));
            }
            let at = here + dir * offset;
            let base = floor(at);
            let f = at - base;
            let a = fetch(i32(base.x), i32(base.y));
            let b = fetch(i32(base.x + dir.x), i32(base.y + dir.y));
            acc += k * mix(a, b, dot(f, dir));
            norm += k;
        }
        result = acc / norm;
    }
    dst[t] = vec4<f32>(result, 1.0);
    if (blur.sigma.w > 0.5) {
        let j = blur.size.w;
        exitance[t] += vec4<f32>(weight(t, 0u, j), weight(t, 1u, j), weight(t, 2u, j), 0.0) * vec4<f32>(result, 0.0);
    }
}

// Without subsurface: local reflection, Rd_total E.
@compute @workgroup_size(8, 8, 1)
fn local_reflection(@builtin(global_invocation_id) id: vec3<u32>) {
    let w = blur.size.x;
    if (id.x >= w || id.y >= blur.size.y) {
        return;
    }
    let t = id.y * w + id.x;
    let n = u32(blur.sigma.z);
    let e = src[t].rgb;
    exitance[t] = vec4<f32>(weight(t, 0u, n) * e.r, weight(t, 1u, n) * e.g, weight(t, 2u, n) * e.b, 0.0);
}
