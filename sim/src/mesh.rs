//! Triangle meshes: loading STL (`stl_io`) and OBJ (`tobj`), and the box mesh the renderer uses.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use glam::Vec3;

/// An indexed triangle mesh in metres, counter-clockwise faces seen from outside.
#[derive(Clone, Debug, PartialEq)]
pub struct TriMesh {
    /// Vertex positions (m).
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`.
    pub indices: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Loads an `.stl` (binary or ASCII) or `.obj` file and scales its coordinates.
    /// The error is a human-readable reason; callers add the file and field.
    pub fn load(path: &Path, scale: Vec3) -> Result<TriMesh, String> {
        if !path.is_file() {
            return Err("file not found".to_string());
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let mesh = match ext.as_deref() {
            Some("stl") => Self::load_stl(path)?,
            Some("obj") => Self::load_obj(path)?,
            _ => return Err("unsupported mesh format: expected .stl or .obj".to_string()),
        };
        let mesh = TriMesh {
            positions: mesh.positions.iter().map(|p| *p * scale).collect(),
            indices: mesh.indices,
        };
        mesh.check()?;
        Ok(mesh)
    }

    fn load_stl(path: &Path) -> Result<TriMesh, String> {
        let file = File::open(path).map_err(|e| e.to_string())?;
        let stl = stl_io::read_stl(&mut BufReader::new(file))
            .map_err(|e| format!("not a valid STL file: {e}"))?;
        let positions = stl
            .vertices
            .iter()
            .map(|v| Vec3::new(v[0], v[1], v[2]))
            .collect();
        let indices = stl
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u32))
            .collect();
        Ok(TriMesh { positions, indices })
    }

    fn load_obj(path: &Path) -> Result<TriMesh, String> {
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        };
        let (models, _materials) =
            tobj::load_obj(path, &opts).map_err(|e| format!("not a valid OBJ file: {e}"))?;
        let mut mesh = TriMesh {
            positions: Vec::new(),
            indices: Vec::new(),
        };
        for m in models {
            let base = mesh.positions.len() as u32;
            mesh.positions.extend(
                m.mesh
                    .positions
                    .chunks_exact(3)
                    .map(|p| Vec3::new(p[0], p[1], p[2])),
            );
            mesh.indices.extend(
                m.mesh
                    .indices
                    .chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
        Ok(mesh)
    }

    /// Checks that the mesh has triangles, finite coordinates and in-range indices.
    pub fn check(&self) -> Result<(), String> {
        if self.indices.is_empty() {
            return Err("the mesh has no triangles".to_string());
        }
        if let Some(p) = self.positions.iter().find(|p| !p.is_finite()) {
            return Err(format!("vertex {p} is not finite"));
        }
        let n = self.positions.len() as u32;
        if let Some((k, t)) = self
            .indices
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i >= n))
        {
            return Err(format!("triangle {k} indexes vertex {t:?} of {n}"));
        }
        let h = self.half_extents();
        if !(h.x > 0.0 && h.y > 0.0 && h.z > 0.0) {
            return Err(format!("the mesh is flat (half extents {h})"));
        }
        Ok(())
    }

    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        )
    }

    /// Half extents of the bounding box.
    pub fn half_extents(&self) -> Vec3 {
        let (lo, hi) = self.bounds();
        (hi - lo) / 2.0
    }

    /// The mesh moved so that its bounding box is centred on the origin.
    pub fn centred(mut self) -> TriMesh {
        let (lo, hi) = self.bounds();
        let c = (lo + hi) / 2.0;
        for p in &mut self.positions {
            *p -= c;
        }
        self
    }

    /// Enclosed volume by the divergence theorem, or `None` when the result is not positive
    /// (an open or inside-out mesh).
    pub fn volume(&self) -> Option<f32> {
        let v: f32 = self
            .indices
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        (v > 0.0).then_some(v)
    }

    /// An axis-aligned box with the given half extents, 12 outward-facing triangles.
    pub fn cuboid(half: Vec3) -> TriMesh {
        let mut positions = Vec::with_capacity(24);
        let mut indices = Vec::with_capacity(12);
        // For each axis and sign, a face with two in-plane axes chosen so that (u × v) = outward normal.
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let mut n = Vec3::ZERO;
                n[axis] = sign;
                let mut u = Vec3::ZERO;
                u[(axis + 1) % 3] = 1.0;
                let v = n.cross(u);
                let base = positions.len() as u32;
                for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    positions.push((n + u * a + v * b) * half);
                }
                indices.push([base, base + 1, base + 2]);
                indices.push([base, base + 2, base + 3]);
            }
        }
        TriMesh { positions, indices }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_is_closed_with_outward_faces() {
        let m = TriMesh::cuboid(Vec3::new(0.1, 0.2, 0.3));
        let v = m.volume().unwrap();
        assert!((v - 0.048).abs() < 1e-6, "volume {v}");
        for t in &m.indices {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let n = (b - a).cross(c - a);
            let centre = (a + b + c) / 3.0;
            assert!(n.dot(centre) > 0.0, "face {t:?} points inwards");
        }
    }

    #[test]
    fn loads_obj_and_stl_and_rejects_garbage() {
        let dir = tempfile::tempdir().unwrap();
        let obj = dir.path().join("t.obj");
        std::fs::write(
            &obj,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
        )
        .unwrap();
        let m = TriMesh::load(&obj, Vec3::splat(0.1)).unwrap();
        assert_eq!(m.indices.len(), 4);
        assert!((m.volume().unwrap() - 1e-3 / 6.0).abs() < 1e-8);

        let stl = dir.path().join("t.stl");
        let tris: Vec<stl_io::Triangle> = m
            .indices
            .iter()
            .map(|t| {
                let v = t.map(|i| {
                    let p = m.positions[i as usize];
                    stl_io::Vertex::new([p.x, p.y, p.z])
                });
                stl_io::Triangle {
                    normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
                    vertices: v,
                }
            })
            .collect();
        let mut f = File::create(&stl).unwrap();
        stl_io::write_stl(&mut f, tris.iter()).unwrap();
        drop(f);
        let s = TriMesh::load(&stl, Vec3::ONE).unwrap();
        assert_eq!(s.indices.len(), 4);
        assert!((s.volume().unwrap() - m.volume().unwrap()).abs() < 1e-9);

        let bad = dir.path().join("bad.stl");
        std::fs::write(&bad, b"\x01\x02garbage").unwrap();
        assert!(TriMesh::load(&bad, Vec3::ONE).is_err());
        let flat = dir.path().join("flat.obj");
        std::fs::write(&flat, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert!(
            TriMesh::load(&flat, Vec3::ONE)
                .unwrap_err()
                .contains("flat")
        );
        assert!(TriMesh::load(&dir.path().join("x.ply"), Vec3::ONE).is_err());
    }
}
