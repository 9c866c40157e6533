// The DIGIT renderer's stages as compute kernels: the same arithmetic as mason-tactile's CPU
// path (`render.rs`, `filter.rs`), in the same order, over the whole image. Every kernel runs one
// invocation per element of a 1-D range laid over a 2-D grid of workgroups.

struct Params {
    width: u32,
    height: u32,
    narrow_len: u32,
    wide_len: u32,
    noise_ox: u32,
    noise_oy: u32,
    noise_stride: u32,
    led_count: u32,
    // The pressed depth's peak, m.
    peak: f32,
    inv_px: f32,
    inv_thickness: f32,
    shininess: f32,
    blur0: f32,
    blur1: f32,
    blur2: f32,
    pixels: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
// Pressed depth, m, one a pixel.
@group(0) @binding(1) var<storage, read> pressed: array<f32>;
// The narrow taps, the wide taps, then per LED (direction, kd) and (colour, ks).
@group(0) @binding(2) var<storage, read> consts: array<f32>;
// Four planes: the narrow Gaussian, the wide one, and each one's horizontal pass.
@group(0) @binding(3) var<storage, read_write> gel: array<f32>;
// The smoothed peaks of this round, as the bits of non-negative floats (ordered as integers).
@group(0) @binding(4) var<storage, read_write> peaks: array<atomic<u32>, 2>;
// Per pixel: the texture's height (pixels), then ka·background RGB.
@group(0) @binding(5) var<storage, read> rest: array<f32>;
// Four planes: the surface's height (pixels), then the shaded R, G, B.
@group(0) @binding(6) var<storage, read_write> surf: array<f32>;
// The camera's noise, grey levels.
@group(0) @binding(7) var<storage, read> noise: array<i32>;
// RGB bytes, four to a word.
@group(0) @binding(8) var<storage, read_write> out: array<u32>;

const GROUP: u32 = 256u;

fn index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * GROUP;
}

// Both Gaussians start from the pressed depth; the peaks start at zero.
@compute @workgroup_size(256)
fn start(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = index(gid, groups);
    if (i < p.pixels) {
        gel[i] = pressed[i];
        gel[p.pixels + i] = pressed[i];
    }
}

@compute @workgroup_size(1)
fn clear_peaks() {
    atomicStore(&peaks[0], 0u);
    atomicStore(&peaks[1], 0u);
}

// Σ_k w_k · in[at + k − c] along a line of `extent` samples `stride` apart from `start`, zero
// outside; taps in order, fused as the CPU's mul_add.
fn line_sum(start: u32, stride: u32, at: u32, extent: u32, taps: u32, len: u32) -> f32 {
    let c = i32(len / 2u);
    var acc = 0.0;
    for (var k = 0u; k < len; k++) {
        let s = i32(at) + i32(k) - c;
        if (s >= 0 && s < i32(extent)) {
            acc = fma(consts[taps + k], gel[start + u32(s) * stride], acc);
        }
    }
    return acc;
}

// Along row y of a plane, and down column x.
fn row_sum(plane: u32, taps: u32, len: u32, x: u32, y: u32) -> f32 {
    return line_sum(plane * p.pixels + y * p.width, 1u, x, p.width, taps, len);
}

fn column_sum(plane: u32, taps: u32, len: u32, x: u32, y: u32) -> f32 {
    return line_sum(plane * p.pixels + x, p.width, y, p.height, taps, len);
}

@compute @workgroup_size(256)
fn rows(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = index(gid, groups);
    if (i < p.pixels) {
        let x = i % p.width;
        let y = i / p.width;
        gel[2u * p.pixels + i] = row_sum(0u, 0u, p.narrow_len, x, y);
        gel[3u * p.pixels + i] = row_sum(1u, p.narrow_len, p.wide_len, x, y);
    }
}

@compute @workgroup_size(256)
fn columns(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = index(gid, groups);
    if (i < p.pixels) {
        let x = i % p.width;
        let y = i / p.width;
        let n = column_sum(2u, 0u, p.narrow_len, x, y);
        let w = column_sum(3u, p.narrow_len, p.wide_len, x, y);
        gel[i] = n;
        gel[p.pixels + i] = w;
        atomicMax(&peaks[0], bitcast<u32>(max(n, 0.0)));
        atomicMax(&peaks[1], bitcast<u32>(max(w, 0.0)));
    }
}

// Renormalised to the pressed depth's peak, floored at the pressed depth.
@compute @workgroup_size(256)
fn renormalise(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = index(gid, groups);
    if (i < p.pixels) {
        for (var g = 0u; g < 2u; g++) {
            let smoothed = bitcast<f32>(atomicLoad(&peaks[g]));
            var r = 1.0;
            if (smoothed > 0.0) {
                r = p.peak / smoothed;
            }
            gel[g * p.pixels + i] = max(r * gel[g * p.pixels + i], pressed[i]);
        }
    }
}

// The textured surface's height in pixels: 2·narrow − wide on the texture.
@compute @workgroup_size(256)
fn height(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = index(gid, groups);
    if (i < p.pixels) {
        let displacement = 2.0 * gel[i] - gel[p.pixels + i];
        surf[i] = rest[4u * i] + displacement * p.inv_px;
    }
}

fn height_at(x: i32, y: i32) -> f32 {
    let cx = u32(clamp(x, 0, i32(p.width) - 1));
    let cy = u32(clamp(y, 0, i32(p.height) - 1));
    return surf[cy * p.width + cx];
}

@compute @workgroup_size(256)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = index(gid, groups);
    if (i >= p.pixels) {
        return;
    }
    let x = i32(i % p.width);
    let y = i32(i / p.width);
    let dx = 0.5 * (height_at(x + 1, y) - height_at(x - 1, y));
    let dy = 0.5 * (height_at(x, y + 1) - height_at(x, y - 1));
    let inv = 1.0 / sqrt(dx * dx + dy * dy + 1.0);
    let n = vec3<f32>(dx * inv, dy * inv, inv);
    let shadow = 1.0 - clamp(pressed[i] * p.inv_thickness, 0.0, 1.0);
    var c = vec3<f32>(rest[4u * i + 1u], rest[4u * i + 2u], rest[4u * i + 3u]) * shadow;
    let leds = p.narrow_len + p.wide_len;
    for (var l = 0u; l < p.led_count; l++) {
        let at = leds + 8u * l;
        let dir = vec3<f32>(consts[at], consts[at + 1u], consts[at + 2u]);
        let kd = consts[at + 3u];
        let color = vec3<f32>(consts[at + 4u], consts[at + 5u], consts[at + 6u]);
        let ks = consts[at + 7u];
        let d = n.x * dir.x + n.y * dir.y + n.z * dir.z;
        let rv = max(2.0 * d * n.z - dir.z, 0.0);
        var specular = pow(rv, p.shininess);
        if (p.shininess == 5.0) {
            specular = rv * rv * rv * rv * rv;
        }
        let alpha = max(d, 0.0) * kd + specular * ks;
        let keep = 1.0 - alpha;
        c = clamp(keep * c + alpha * color, vec3<f32>(0.0), vec3<f32>(255.0));
    }
    surf[p.pixels + i] = c.x;
    surf[2u * p.pixels + i] = c.y;
    surf[3u * p.pixels + i] = c.z;
}

fn shaded_at(x: i32, y: i32, channel: u32) -> f32 {
    let cx = u32(clamp(x, 0, i32(p.width) - 1));
    let cy = u32(clamp(y, 0, i32(p.height) - 1));
    return surf[(1u + channel) * p.pixels + cy * p.width + cx];
}

fn blurred_row(x: i32, y: i32, channel: u32) -> f32 {
    return p.blur0 * shaded_at(x - 1, y, channel) + p.blur1 * shaded_at(x, y, channel) + p.blur2 * shaded_at(x + 1, y, channel);
}

// One byte of the image: the 3 × 3 blur, rounded, plus the camera's noise.
fn byte_at(b: u32) -> u32 {
    let pixel = b / 3u;
    let channel = b % 3u;
    let x = i32(pixel % p.width);
    let y = i32(pixel / p.width);
    let v = p.blur0 * blurred_row(x, y - 1, channel) + p.blur1 * blurred_row(x, y, channel) + p.blur2 * blurred_row(x, y + 1, channel);
    // Nearest, ties to even, as the CPU path rounds.
    let level = i32(round(clamp(v, 0.0, 255.0)));
    let n = noise[(u32(y) + p.noise_oy) * p.noise_stride + 3u * (u32(x) + p.noise_ox) + channel];
    return u32(clamp(level + n, 0, 255));
}

@compute @workgroup_size(256)
fn pack(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let word = index(gid, groups);
    let bytes = 3u * p.pixels;
    if (4u * word >= bytes) {
        return;
    }
    var packed = 0u;
    for (var k = 0u; k < 4u; k++) {
        let b = 4u * word + k;
        if (b < bytes) {
            packed = packed | (byte_at(b) << (8u * k));
        }
    }
    out[word] = packed;
}
