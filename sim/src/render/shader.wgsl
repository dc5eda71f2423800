// One pass that writes colour, linear depth (metres along the optical axis) and the instance id.
//
// Frames: everything here is in the camera optical frame (x right, y down, z forward), except
// `local_pos` and `cam_local`, which are in the instance's body frame.
//
// Two fragment entry points share one vertex shader:
// - fs_mesh: triangle meshes (boxes, STL/OBJ), flat shaded from screen-space derivatives;
// - fs_analytic: spheres, cylinders and capsules ray-cast exactly inside a proxy box, so their
//   depth and silhouettes match the physics shapes instead of a tessellation.

struct Globals {
    proj: mat4x4<f32>,
    // xyz: unit vector towards the light (optical frame); w: unused.
    light: vec4<f32>,
    // x: ambient, y: diffuse weight.
    shade: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

struct VIn {
    @location(0) pos: vec3<f32>,
    // camera_from_local, by columns (rigid: rotation and translation only).
    @location(1) m0: vec4<f32>,
    @location(2) m1: vec4<f32>,
    @location(3) m2: vec4<f32>,
    @location(4) m3: vec4<f32>,
    @location(5) colour: vec4<f32>,
    // xyz: proxy half extents (analytic shapes; unit-cube vertices are scaled by it), w: radius.
    @location(6) params: vec4<f32>,
    // xyz: camera origin in the body frame; w: half height (cylinder, capsule).
    @location(7) cam_local: vec4<f32>,
    // x: shape kind (0 mesh, 1 sphere, 2 cylinder, 3 capsule), y: instance id.
    @location(8) kind_id: vec2<u32>,
};

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) view_pos: vec3<f32>,
    @location(1) local_pos: vec3<f32>,
    @location(2) @interpolate(flat) colour: vec4<f32>,
    @location(3) @interpolate(flat) params: vec4<f32>,
    @location(4) @interpolate(flat) cam_local: vec4<f32>,
    @location(5) @interpolate(flat) kind_id: vec2<u32>,
    @location(6) @interpolate(flat) axis: vec3<f32>,
    @location(7) @interpolate(flat) centre: vec3<f32>,
};

@vertex
fn vs_main(v: VIn) -> VOut {
    var local = v.pos;
    if (v.kind_id.x != 0u) {
        local = v.pos * v.params.xyz;
    }
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    let view = m * vec4<f32>(local, 1.0);
    var out: VOut;
    out.clip = g.proj * view;
    out.view_pos = view.xyz;
    out.local_pos = local;
    out.colour = v.colour;
    out.params = v.params;
    out.cam_local = v.cam_local;
    out.kind_id = v.kind_id;
    out.axis = v.m2.xyz;
    out.centre = v.m3.xyz;
    return out;
}

fn shade(albedo: vec3<f32>, n_in: vec3<f32>, view_pos: vec3<f32>) -> vec4<f32> {
    var n = normalize(n_in);
    // Two-sided: light the side that faces the camera.
    if (dot(n, view_pos) > 0.0) {
        n = -n;
    }
    let diffuse = max(dot(n, g.light.xyz), 0.0);
    return vec4<f32>(albedo * (g.shade.x + g.shade.y * diffuse), 1.0);
}

struct MeshOut {
    @location(0) colour: vec4<f32>,
    @location(1) depth: u32,
    @location(2) id: u32,
};

@fragment
fn fs_mesh(in: VOut) -> MeshOut {
    let n = cross(dpdx(in.view_pos), dpdy(in.view_pos));
    var out: MeshOut;
    out.colour = shade(in.colour.rgb, n, in.view_pos);
    out.depth = bitcast<u32>(in.view_pos.z);
    out.id = in.kind_id.y;
    return out;
}

// Ray parameter of the first hit of the ray ro + t·rd (|rd| = 1) with the shape, or -1.
fn hit_sphere(ro: vec3<f32>, rd: vec3<f32>, r: f32) -> f32 {
    let b = dot(ro, rd);
    // Distance² from the centre to the ray, computed without cancellation.
    let q = ro - b * rd;
    let h = r * r - dot(q, q);
    if (h < 0.0) {
        return -1.0;
    }
    return -b - sqrt(h);
}

fn hit_cylinder(ro: vec3<f32>, rd: vec3<f32>, r: f32, hh: f32) -> f32 {
    var best = -1.0;
    let a = dot(rd.xy, rd.xy);
    if (a > 1e-12) {
        let b = dot(ro.xy, rd.xy) / a;
        let q = ro.xy - b * rd.xy;
        let h = (r * r - dot(q, q)) / a;
        if (h >= 0.0) {
            let t = -b - sqrt(h);
            let z = ro.z + t * rd.z;
            if (t > 0.0 && abs(z) <= hh) {
                best = t;
            }
        }
    }
    if (abs(rd.z) > 1e-12) {
        let zc = select(-hh, hh, ro.z > 0.0);
        let t = (zc - ro.z) / rd.z;
        let p = ro.xy + t * rd.xy;
        if (t > 0.0 && dot(p, p) <= r * r && (best < 0.0 || t < best)) {
            best = t;
        }
    }
    return best;
}

fn hit_capsule(ro: vec3<f32>, rd: vec3<f32>, r: f32, hh: f32) -> f32 {
    // Segment from (0, 0, -s) to (0, 0, s), s = half height minus radius.
    let s = hh - r;
    var best = -1.0;
    let a = dot(rd.xy, rd.xy);
    if (a > 1e-12) {
        let b = dot(ro.xy, rd.xy) / a;
        let q = ro.xy - b * rd.xy;
        let h = (r * r - dot(q, q)) / a;
        if (h >= 0.0) {
            let t = -b - sqrt(h);
            let z = ro.z + t * rd.z;
            if (t > 0.0 && abs(z) <= s) {
                best = t;
            }
        }
    }
    for (var k = 0; k < 2; k++) {
        let c = vec3<f32>(0.0, 0.0, select(-s, s, k == 1));
        let t = hit_sphere(ro - c, rd, r);
        if (t > 0.0 && (best < 0.0 || t < best)) {
            best = t;
        }
    }
    return best;
}

struct AnalyticOut {
    @location(0) colour: vec4<f32>,
    @location(1) depth: u32,
    @location(2) id: u32,
    @builtin(frag_depth) frag_depth: f32,
};

@fragment
fn fs_analytic(in: VOut) -> AnalyticOut {
    let kind = in.kind_id.x;
    let ro = in.cam_local.xyz;
    let rd = normalize(in.local_pos - ro);
    let r = in.params.w;
    let hh = in.cam_local.w;
    var t = -1.0;
    if (kind == 1u) {
        t = hit_sphere(ro, rd, r);
    } else if (kind == 2u) {
        t = hit_cylinder(ro, rd, r, hh);
    } else {
        t = hit_capsule(ro, rd, r, hh);
    }
    if (t <= 0.0) {
        discard;
    }
    // The body frame is rigidly attached to the camera frame: distances agree.
    let hit = normalize(in.view_pos) * t;
    let d = hit - in.centre;
    let along = dot(d, in.axis);
    var n = d;
    if (kind == 2u) {
        if (abs(along) >= hh * 0.99999 && dot(d - along * in.axis, d - along * in.axis) < r * r * 0.9999) {
            n = in.axis * sign(along);
        } else {
            n = d - along * in.axis;
        }
    } else if (kind == 3u) {
        let s = hh - r;
        n = d - clamp(along, -s, s) * in.axis;
    }
    let clip = g.proj * vec4<f32>(hit, 1.0);
    var out: AnalyticOut;
    out.colour = shade(in.colour.rgb, n, hit);
    out.depth = bitcast<u32>(hit.z);
    out.id = in.kind_id.y;
    out.frag_depth = clip.z / clip.w;
    return out;
}
