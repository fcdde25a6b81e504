//! The part file (`PART.toml`): the user's own product, from a mesh.
//!
//! ```toml
//! name = "hex_nut_m16"
//! mesh = "hex_nut_m16.stl"     # relative to this file; binary or ASCII STL, OBJ or PLY
//! mesh_units = "mm"            # "m" or "mm"
//! mass = 0.031                 # kg; or density = 7850 (kg/m^3): mass from the closed mesh's volume
//! friction = 0.4
//! hand = "two-finger"          # or "suction": the hand that picks it
//! objects_per_pile = [8, 14]   # or one number
//! scale_jitter = 0.05          # optional: each instance scaled by 1 +- this (seeded)
//! max_hulls = 32               # optional: most convex pieces of the physics shape (1..=64)
//! ```
//!
//! The mesh (checked closed and consistently wound by [`super::mesh`]) is converted to metres and
//! moved so that its centre of mass (the divergence theorem over the closed mesh, uniform density)
//! is the body origin. Physics and the judge's contact queries use its convex decomposition
//! (parry's V-HACD, at most `max_hulls` hulls); the camera and the sensor see the triangle mesh
//! itself; mass and inertia come from the mesh, not from the (overlapping) hulls.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use parry3d::mass_properties::MassProperties;
use parry3d::math::Vector;
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::VHACDParameters;
use rand::Rng;
use serde::Deserialize;

use super::kind::Hand;
use super::mesh::Mesh;
use super::objects::ObjectModel;
use super::scene::ObjectProps;
use super::shape_desc::ShapeDesc;
use crate::error::{Error, Result};

/// Largest part file read (bytes).
const MAX_PART_BYTES: u64 = 1 << 16;
/// Largest part size (m, bounding-box side); anything bigger is a unit mistake or not a bin part.
pub(super) const MAX_PART_SIZE: f64 = 1.0;
/// Smallest part size (m): below a millimetre a depth camera sees nothing of it.
pub(super) const MIN_PART_SIZE: f64 = 0.001;

/// `objects_per_pile`: one number or an inclusive range.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
enum PileCount {
    One(usize),
    Range([usize; 2]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    name: String,
    mesh: PathBuf,
    mesh_units: String,
    mass: Option<f64>,
    density: Option<f64>,
    friction: f64,
    hand: String,
    objects_per_pile: PileCount,
    #[serde(default)]
    scale_jitter: f64,
    #[serde(default = "default_max_hulls")]
    max_hulls: u32,
}

fn default_max_hulls() -> u32 {
    32
}

/// Where a dataset copies the mesh that the part file `text` names as `mesh` (found at
/// `mesh_path`), and the text of the part file's copy. A path that stays below the part file's
/// folder (`nut.stl`, `meshes/nut.stl`) is kept, so the copy is the user's file byte for byte;
/// one that leaves it (`../meshes/nut.stl`, `/abs/nut.stl`) would point elsewhere from the
/// dataset, so the mesh goes beside the copy and the copy's `mesh` key names it (the copy is
/// then re-serialised and loses the file's comments).
fn dataset_copy(text: &str, mesh: &Path, mesh_path: &Path) -> std::result::Result<(String, String), String> {
    use std::path::Component;
    let parts: Option<Vec<String>> = mesh
        .components()
        .map(|c| match c {
            Component::Normal(n) => Some(n.to_string_lossy().into_owned()),
            Component::CurDir => Some(String::new()),
            _ => None,
        })
        .collect();
    if let Some(parts) = parts {
        let name: Vec<String> = parts.into_iter().filter(|p| !p.is_empty()).collect();
        if !name.is_empty() {
            return Ok((name.join("/"), text.to_string()));
        }
    }
    let name = mesh_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| format!("mesh `{}`: not a file path", mesh.display()))?;
    let mut table: toml::Table = toml::from_str(text).map_err(|e| e.message().replace('\n', " "))?;
    table.insert("mesh".into(), toml::Value::String(name.clone()));
    let copy = toml::to_string(&table).map_err(|e| e.to_string())?;
    Ok((name, copy))
}

/// A loaded part: its mesh in metres about its centre of mass, its convex decomposition and its
/// physical properties.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// The part's name (`name`).
    pub name: String,
    /// The part file.
    pub path: PathBuf,
    /// The part file's text as the user wrote it.
    pub text: String,
    /// The part file as a dataset copies it (`part.toml`): [`Part::text`] where its `mesh` path
    /// reads the same from the dataset folder, else with `mesh` naming the copy beside it.
    pub copy_text: String,
    /// Where a dataset puts its copy of the mesh (relative to the dataset folder, `/`-separated),
    /// and the mesh file's bytes.
    pub mesh_file: (String, Vec<u8>),
    /// Vertices (m, body frame: the centre of mass at the origin).
    pub vertices: Vec<[f32; 3]>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// The convex decomposition: each hull's points (m, body frame).
    pub hulls: Vec<Vec<[f32; 3]>>,
    /// Mass of the unscaled part (kg).
    pub mass: f64,
    /// Volume of the closed mesh (m^3).
    pub volume: f64,
    /// Friction coefficient.
    pub friction: f32,
    /// The hand that picks it.
    pub hand: Hand,
    /// Objects per pile, inclusive range.
    pub objects_per_pile: [usize; 2],
    /// Each instance is scaled by a factor drawn uniformly in `1 +- scale_jitter`.
    pub scale_jitter: f64,
}

impl Part {
    /// Reads a part file and its mesh; every error names the file at fault.
    pub fn load(path: &Path) -> Result<Part> {
        let len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
        if len > MAX_PART_BYTES {
            return Err(Error::format(path, format!("{len} bytes: a part file is at most {MAX_PART_BYTES}")));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |reason: String| Error::Config { path: path.to_path_buf(), reason };
        let file: PartFile = toml::from_str(&text).map_err(|e| bad(e.message().replace('\n', " ")))?;
        if file.name.is_empty()
            || !file.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            || file.name.len() > 64
        {
            return Err(bad(format!("name `{}`: use 1-64 letters, digits, `_` or `-`", file.name)));
        }
        let hand: Hand = file.hand.parse().map_err(|e: Error| bad(e.to_string()))?;
        let units = match file.mesh_units.as_str() {
            "m" => 1.0,
            "mm" => 0.001,
            u => return Err(bad(format!("mesh_units `{u}`: expected \"m\" or \"mm\""))),
        };
        if !(file.friction.is_finite() && (0.0..=3.0).contains(&file.friction)) {
            return Err(bad(format!("friction {}: must be in [0, 3]", file.friction)));
        }
        if !(file.scale_jitter.is_finite() && (0.0..=0.5).contains(&file.scale_jitter)) {
            return Err(bad(format!("scale_jitter {}: must be in [0, 0.5]", file.scale_jitter)));
        }
        if !(1..=64).contains(&file.max_hulls) {
            return Err(bad(format!("max_hulls {}: must be in 1..=64", file.max_hulls)));
        }
        let objects_per_pile = match file.objects_per_pile {
            PileCount::One(n) => [n, n],
            PileCount::Range(r) => r,
        };
        if objects_per_pile[0] == 0 || objects_per_pile[0] > objects_per_pile[1] || objects_per_pile[1] > 200 {
            return Err(bad(format!("objects_per_pile {objects_per_pile:?}: must be 1..=200, low <= high")));
        }
        let mesh_path = path.parent().unwrap_or(Path::new(".")).join(&file.mesh);
        let mesh = Mesh::load(&mesh_path)?.scaled(units);
        let size = mesh.extent();
        if size > MAX_PART_SIZE {
            return Err(Error::format(
                &mesh_path,
                format!(
                    "{size:.3} m across in mesh_units = \"{}\": bigger than any bin part (wrong units?)",
                    file.mesh_units
                ),
            ));
        }
        if size < MIN_PART_SIZE {
            return Err(Error::format(
                &mesh_path,
                format!(
                    "{size:e} m across in mesh_units = \"{}\": smaller than a millimetre (wrong units?)",
                    file.mesh_units
                ),
            ));
        }
        let (volume, com) = mesh.volume_and_centroid();
        let mass = match (file.mass, file.density) {
            (Some(m), None) if m.is_finite() && m > 0.0 && m <= 100.0 => m,
            (None, Some(d)) if d.is_finite() && d > 0.0 && d <= 25_000.0 => d * volume,
            (Some(_), Some(_)) => return Err(bad("give mass or density, not both".into())),
            (None, None) => return Err(bad("missing mass (kg) or density (kg/m^3)".into())),
            _ => return Err(bad("mass must be in (0, 100] kg, density in (0, 25000] kg/m^3".into())),
        };
        let vertices: Vec<[f32; 3]> = mesh
            .vertices
            .iter()
            .map(|v| [(v[0] - com[0]) as f32, (v[1] - com[1]) as f32, (v[2] - com[2]) as f32])
            .collect();
        let hulls = decompose(&vertices, &mesh.triangles, file.max_hulls);
        if hulls.is_empty() {
            return Err(Error::format(&mesh_path, "the convex decomposition found no solid piece"));
        }
        let mesh_bytes = std::fs::read(&mesh_path).map_err(|e| Error::io(&mesh_path, e))?;
        let (mesh_name, copy_text) = dataset_copy(&text, &file.mesh, &mesh_path).map_err(bad)?;
        Ok(Part {
            name: file.name,
            path: path.to_path_buf(),
            text,
            copy_text,
            mesh_file: (mesh_name, mesh_bytes),
            vertices,
            triangles: mesh.triangles,
            hulls,
            mass,
            volume,
            friction: file.friction as f32,
            hand,
            objects_per_pile,
            scale_jitter: file.scale_jitter,
        })
    }

    /// The number of objects in pile `seed` (drawn in `objects_per_pile` from the seed alone).
    pub fn pile_size(&self, seed: u64) -> usize {
        let [lo, hi] = self.objects_per_pile;
        lo + (seed % (hi - lo + 1) as u64) as usize
    }

    /// One instance: scaled by a draw from `rng` (when `scale_jitter` > 0), its shape description,
    /// and its props with the mesh's mass properties.
    pub fn make_object(&self, rng: &mut impl Rng) -> ObjectModel {
        let s = if self.scale_jitter > 0.0 {
            rng.random_range(1.0 - self.scale_jitter..1.0 + self.scale_jitter) as f32
        } else {
            1.0
        };
        let scale = |p: &[f32; 3]| p.map(|c| c * s);
        let desc = ShapeDesc::Mesh {
            vertices: self.vertices.iter().map(scale).collect(),
            triangles: self.triangles.clone(),
            hulls: self.hulls.iter().map(|h| h.iter().map(scale).collect()).collect(),
        };
        let shape = desc.to_shape().expect("a part's checked mesh and hulls build");
        let mass = (self.mass * (s as f64).powi(3)) as f32;
        let props = ObjectProps {
            kind: None,
            mass,
            local_com: Vector::ZERO,
            friction: self.friction,
            mass_properties: Some(desc.mesh_mass_properties(mass).expect("a mesh description")),
        };
        let params = BTreeMap::from([("scale".to_string(), s), ("mass".to_string(), mass)]);
        ObjectModel { desc, shape, props, params }
    }
}

/// V-HACD of the mesh: at most `max_hulls` convex hulls, each as its points. Deterministic (no
/// random draws), so the same mesh gives the same hulls.
fn decompose(vertices: &[[f32; 3]], triangles: &[[u32; 3]], max_hulls: u32) -> Vec<Vec<[f32; 3]>> {
    let pts: Vec<Vector> = vertices.iter().map(|v| Vector::from(*v)).collect();
    let params = VHACDParameters { max_convex_hulls: max_hulls, resolution: 64, ..VHACDParameters::default() };
    let shape = SharedShape::convex_decomposition_with_params(&pts, triangles, &params);
    let Some(compound) = shape.as_compound() else { return Vec::new() };
    compound
        .shapes()
        .iter()
        .filter_map(|(_, s)| s.as_convex_polyhedron())
        .map(|p| p.points().iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>())
        .filter(|h: &Vec<[f32; 3]>| h.len() >= 4)
        .collect()
}

/// Mass properties of a closed triangle mesh of total `mass` (parry's divergence-theorem sum over
/// tetrahedra), for [`ShapeDesc::mesh_mass_properties`].
pub(super) fn mesh_mass_properties(vertices: &[[f32; 3]], triangles: &[[u32; 3]], mass: f32) -> MassProperties {
    let pts: Vec<Vector> = vertices.iter().map(|v| Vector::from(*v)).collect();
    let mut mp = MassProperties::from_trimesh(1.0, &pts, triangles);
    mp.set_mass(mass, true);
    mp
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# my part\nname = \"nut\"\nmesh = \"MESH\"\nmass = 0.03\n";

    fn copy(mesh: &str) -> (String, String) {
        let text = TEXT.replace("MESH", mesh);
        dataset_copy(&text, Path::new(mesh), &Path::new("/parts").join(mesh)).unwrap()
    }

    #[test]
    fn a_mesh_below_the_part_file_keeps_its_path_and_the_copy_is_the_file() {
        for (mesh, name) in [("nut.stl", "nut.stl"), ("meshes/nut.stl", "meshes/nut.stl"), ("./m/nut.stl", "m/nut.stl")]
        {
            let (got, text) = copy(mesh);
            assert_eq!(got, name);
            assert_eq!(text, TEXT.replace("MESH", mesh), "{mesh}: the copy is the user's file");
        }
    }

    #[test]
    fn a_mesh_outside_the_part_folder_goes_beside_the_copy_which_names_it() {
        for mesh in ["../meshes/nut.stl", "/abs/meshes/nut.stl"] {
            let (name, text) = copy(mesh);
            assert_eq!(name, "nut.stl");
            let table: toml::Table = toml::from_str(&text).unwrap();
            assert_eq!(table["mesh"].as_str(), Some("nut.stl"), "{mesh}");
            assert_eq!(table["name"].as_str(), Some("nut"));
            assert_eq!(table["mass"].as_float(), Some(0.03));
        }
    }
}
