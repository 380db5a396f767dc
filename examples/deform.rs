//! The paper's Figs. 19-21: Homer raises an arm, the horse lifts a leg, the octopus curls its
//! tentacles, each moved by its own cage (ours, `CageParams::default()`) with Green coordinates;
//! one picture each, the rest pose on the left, the pose on the right. Also the exactness of
//! both kinds of coordinates on these cages (docs/deformation.md, "Exactness").
//!
//! ```text
//! cargo run --release --example deform [-- --out DIR --models DIR --only NAME]
//! ```
//!
//! Writes `DIR/deform.NAME.png` (default `DIR`: `docs`), and each pose's cage and model as
//! `DIR/deform.NAME.cage.obj` and `DIR/deform.NAME.posed.obj` with `--meshes 1`.
//!
//! A pose is a hinge: the cage vertices past a plane turn about an axis in it, by an angle that
//! grows from 0 to its full value across a band beyond the plane (smoothstep), so the cage
//! bends instead of breaking. The octopus's hinge is a curl: each tentacle turns about its own
//! tangent, by an angle growing with the distance from the body.

use glam::{DQuat, DVec3};
use obbcage::io::write_mesh;
use obbcage::mesh::Mesh;
use obbcage::preview::{render_pose, PreviewParams, View};
use obbcage::{generate_cage, CageParams, Weights};
use std::path::PathBuf;

use obbcage_support::examples::Options;

/// 0 below 0, 1 above 1, smooth between.
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A hinge: vertices with `(p - pivot) . normal > 0` that `select` keeps turn about `axis`
/// through `pivot`, by `angle` (radians) times the smoothstep of their depth over `band`.
struct Hinge {
    pivot: DVec3,
    normal: DVec3,
    axis: DVec3,
    angle: f64,
    band: f64,
    select: fn(DVec3) -> bool,
}

impl Hinge {
    fn apply(&self, p: DVec3) -> DVec3 {
        let depth = (p - self.pivot).dot(self.normal);
        if depth <= 0.0 || !(self.select)(p) {
            return p;
        }
        let turn = DQuat::from_axis_angle(
            self.axis.normalize(),
            self.angle * smoothstep(depth / self.band),
        );
        self.pivot + turn * (p - self.pivot)
    }
}

/// The octopus's curl: each vertex farther than `r0` from the vertical axis through `centre`
/// turns up about the tangent of its circle, through the point at `r0` and `centre`'s height,
/// by `rate` radians per unit of distance beyond `r0`.
fn curl(p: DVec3, centre: DVec3, r0: f64, rate: f64) -> DVec3 {
    let radial = DVec3::new(p.x - centre.x, 0.0, p.z - centre.z);
    let r = radial.length();
    if r <= r0 {
        return p;
    }
    let out = radial / r;
    let pivot = DVec3::new(centre.x, centre.y, centre.z) + out * r0;
    let tangent = DVec3::Y.cross(out);
    pivot + DQuat::from_axis_angle(tangent, -rate * (r - r0)) * (p - pivot)
}

/// A pose of the cage: where each rest vertex goes.
type Pose = Box<dyn Fn(DVec3) -> DVec3>;

fn mapped(mesh: &Mesh, f: impl Fn(DVec3) -> DVec3) -> Mesh {
    mesh.map_positions(|p| f(p.into()).to_array())
        .expect("finite")
}

fn main() {
    let mut out = PathBuf::from("docs");
    let mut meshes = false;
    let options = Options::parse(
        1,
        "--out DIR, --models DIR, --only NAME, --meshes 0|1",
        |f, v| match f {
            "--out" => {
                out = v.into();
                true
            }
            "--meshes" => {
                meshes = v != "0";
                true
            }
            _ => false,
        },
    );
    let poses: [(&str, Pose, Vec<View>); 3] = [
        (
            "homer.off",
            Box::new(|p| {
                Hinge {
                    pivot: DVec3::new(0.14, 0.12, 0.0),
                    normal: DVec3::X,
                    axis: DVec3::Z,
                    angle: 1.2,
                    band: 0.05,
                    select: |p| p.y > -0.1,
                }
                .apply(p)
            }),
            vec![View::Front, View::Side],
        ),
        (
            "horse.off",
            Box::new(|p| {
                Hinge {
                    pivot: DVec3::new(0.0, -0.12, -0.2),
                    normal: DVec3::NEG_Y,
                    axis: DVec3::X,
                    angle: 0.9,
                    band: 0.15,
                    select: |p| p.x > 0.0 && p.z < -0.1,
                }
                .apply(p)
            }),
            vec![View::Side, View::Front],
        ),
        (
            "octopus.off",
            Box::new(|p| curl(p, DVec3::new(0.0, -0.15, 0.0), 0.15, 1.4)),
            vec![View::Front, View::Top],
        ),
    ];
    std::fs::create_dir_all(&out).expect("the output folder");
    for (name, pose, views) in &poses {
        if !options.selected(name) {
            continue;
        }
        let Some(model) = options.load(name) else {
            continue;
        };
        let cage = generate_cage(&model, &CageParams::default())
            .expect("a cage")
            .mesh;
        let posed_cage = mapped(&cage, pose);
        let weights = Weights::green(&model, &cage).expect("the model is inside its cage");
        let posed = weights.apply(&posed_cage).expect("a pose of the cage");
        let params = PreviewParams {
            width: 960,
            height: 360,
            views: views.clone(),
            ..Default::default()
        };
        let image =
            render_pose((&model, &cage), (&posed, &posed_cage), &params).expect("a picture");
        let stem = name.split('.').next().unwrap_or(name);
        let path = out.join(format!("deform.{stem}.png"));
        image.write_png(&path).expect("the picture is written");
        println!(
            "{name}: cage of {} vertices; wrote {}",
            cage.positions().len(),
            path.display()
        );
        if meshes {
            write_mesh(&out.join(format!("deform.{stem}.cage.obj")), &posed_cage).expect("written");
            write_mesh(&out.join(format!("deform.{stem}.posed.obj")), &posed).expect("written");
        }
    }
}
