//! `obbcage bind` and `obbcage deform`: deformation with the cage (the paper's section 4), the
//! weights computed once and applied to each pose.

use crate::check::refuse_swapped;
use crate::outputs::{check_output, check_output_path, write_failure};
use crate::{Failure, EXIT_FAILED};
use clap::Args;
use obbcage::io;
use obbcage::preview::{self, PreviewParams, View};
use obbcage::{Coordinates, DeformError, DeformParams, Mesh, Precision, Weights};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub(crate) struct BindArgs {
    /// The model (.obj, .off, .ply, .stl, .glb, .gltf).
    pub(crate) model: PathBuf,

    /// The rest cage: closed, oriented outward (every cage obbcage writes is).
    #[arg(long, value_name = "REST")]
    pub(crate) cage: PathBuf,

    /// Which coordinates bind the model to the cage.
    #[arg(long, value_enum, default_value = "green")]
    pub(crate) coords: Coordinates,

    /// How the weights are stored.
    #[arg(long, value_enum, default_value = "f64")]
    pub(crate) precision: Precision,

    /// Where to write the weights (a binary file of obbcage's; any name, e.g. model.weights).
    #[arg(short, long, value_name = "WEIGHTS")]
    pub(crate) output: PathBuf,

    /// Print nothing but errors and warnings.
    #[arg(short, long)]
    pub(crate) quiet: bool,
}

#[derive(Args)]
pub(crate) struct DeformArgs {
    /// The model (.obj, .off, .ply, .stl, .glb, .gltf). Optional with --weights, which hold its triangles;
    /// checked against them when given.
    pub(crate) model: Option<PathBuf>,

    /// The rest cage (the cage the model was made in). Required without --weights; with them,
    /// optional and checked against them.
    #[arg(long, value_name = "REST")]
    pub(crate) cage: Option<PathBuf>,

    /// Weights from `obbcage bind`, instead of computing them from MODEL and --cage.
    #[arg(long, value_name = "WEIGHTS")]
    pub(crate) weights: Option<PathBuf>,

    /// The posed cage: the rest cage with its vertices moved (the same vertices and triangles,
    /// in the same order). Several poses: one output each, numbered (in glTF, one morph target
    /// each in one file).
    #[arg(long = "to", value_name = "DEFORMED", required = true, num_args = 1..)]
    pub(crate) to: Vec<PathBuf>,

    /// Which coordinates, when computing the weights [default: green, or mvc when the model
    /// is not inside the cage, as a cage posed by another cage may not be]; weights files say
    /// their own.
    #[arg(long, value_enum, conflicts_with = "weights")]
    pub(crate) coords: Option<Coordinates>,

    /// Where to write the posed model; the format follows the extension. An OBJ or PLY MODEL
    /// written as OBJ or PLY keeps its file (split vertices, polygons, uv, normals carried,
    /// groups, materials, properties), only its positions changed. With several --to,
    /// the K-th pose goes to OUT with ".K" before the extension (out.1.obj, out.2.obj, ...),
    /// except in glTF (.glb, .gltf): one file, the rest pose with one morph target per pose.
    #[arg(short, long, value_name = "OUT")]
    pub(crate) output: PathBuf,

    /// With a glTF OUT: add an animation that steps from the rest pose through the poses, FPS
    /// poses a second.
    #[arg(long, value_name = "FPS")]
    pub(crate) animate: Option<f64>,

    /// Draw the model and its cage before (left) and after (right) into this PNG (numbered
    /// like OUT with several --to).
    #[arg(long, value_name = "FILE.png")]
    pub(crate) preview: Option<PathBuf>,

    /// Width of the preview in pixels (split between the two poses and their views).
    #[arg(long, default_value_t = 1200)]
    pub(crate) preview_width: u32,

    /// Height of the preview in pixels.
    #[arg(long, default_value_t = 450)]
    pub(crate) preview_height: u32,

    /// Each pose's views, left to right, comma-separated (one to four).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "front,side")]
    pub(crate) preview_views: Vec<View>,

    /// Print nothing but errors and warnings.
    #[arg(short, long)]
    pub(crate) quiet: bool,
}

/// A library error about `path`, with the exit code its kind calls for.
fn failure(path: &Path, e: DeformError) -> Failure {
    crate::library_failure(path, e.into())
}

fn load(path: &Path, what: &str, say: &impl Fn(String)) -> Result<Mesh, Failure> {
    crate::load_as(path, Some(what), say)
}

/// The model with its file kept, so that the posed model goes out as it came in.
fn load_model(path: &Path, say: &impl Fn(String)) -> Result<io::ModelFile, Failure> {
    let t = Instant::now();
    let model = io::ModelFile::read(path).map_err(|e| Failure::input(e.to_string()))?;
    let mesh = model.mesh();
    let split = if model.file_vertices() == mesh.positions().len() {
        String::new()
    } else {
        format!(" ({} in the file)", model.file_vertices())
    };
    say(format!(
        "load      {}: model of {} vertices{split}, {} triangles  ({:.3} s)",
        path.display(),
        mesh.positions().len(),
        mesh.triangles().len(),
        t.elapsed().as_secs_f64()
    ));
    Ok(model)
}

/// What to do when Green coordinates find model vertices outside the cage.
#[derive(Clone, Copy, PartialEq)]
enum Fallback {
    /// Refuse (exit 2): the coordinates were asked for.
    Refuse,
    /// Bind with mean value coordinates instead, with a note: they extend outside the cage,
    /// which posing one cage by another needs (ours may lie partly outside theirs).
    MeanValue,
}

/// Binds `model` to `cage`, with the line that says so and the warning for mean value
/// coordinates outside the cage.
fn bind_weights(
    model: (&Path, &Mesh),
    cage: (&Path, &Mesh),
    params: &DeformParams,
    fallback: Fallback,
    say: &impl Fn(String),
) -> Result<Weights, Failure> {
    let t = Instant::now();
    let mut params = *params;
    let bound = match Weights::bind(model.1, cage.1, &params) {
        Err(DeformError::NotInside { count, total, .. }) if fallback == Fallback::MeanValue => {
            eprintln!(
                "obbcage: note: {}: {count} of {total} model vertices are not inside the cage {}, so mean value coordinates are used (--coords green refuses)",
                model.0.display(),
                cage.0.display()
            );
            params.coordinates = Coordinates::MeanValue;
            Weights::bind(model.1, cage.1, &params)
        }
        bound => bound,
    };
    let params = &params;
    let weights = bound.map_err(|e| match e {
        DeformError::NotInside { .. } => failure(model.0, e),
        e => failure(cage.0, e),
    })?;
    say(format!(
        "bind      {} coordinates: {} x {} weights, {} bytes a vertex ({:.1} MiB)  ({:.3} s)",
        params.coordinates.name(),
        weights.model_vertices(),
        weights.row_len(),
        weights.bytes_per_vertex(),
        (weights.bytes_per_vertex() * weights.model_vertices()) as f64 / (1 << 20) as f64,
        t.elapsed().as_secs_f64()
    ));
    if weights.outside() > 0 {
        eprintln!(
            "obbcage: warning: {}: {} of {} model vertices are outside the cage {}; mean value coordinates extend there, but follow the cage less closely",
            model.0.display(),
            weights.outside(),
            weights.model_vertices(),
            cage.0.display()
        );
        // Outside the cage, mean value coordinates are not defined everywhere: where the
        // weights cancel out, a vertex has no place, in any pose. The rest pose finds them.
        if let Err(DeformError::NonFinite(why)) = weights.apply(cage.1) {
            return Err(Failure::input(format!(
                "{}: mean value coordinates are not defined at a model vertex outside the cage {} (their weights cancel out there: {why}); use a cage that encloses the model",
                model.0.display(),
                cage.0.display()
            )));
        }
    }
    Ok(weights)
}

/// `obbcage bind MODEL --cage REST -o WEIGHTS`.
pub(crate) fn bind(args: &BindArgs) -> Result<(), Failure> {
    check_output_path(&args.output, &args.model, "weights file")?;
    check_output_path(&args.output, &args.cage, "weights file")?;
    let say = |line: String| {
        if !args.quiet {
            eprintln!("{line}");
        }
    };
    let model = load(&args.model, "model", &say)?;
    let cage = load(&args.cage, "cage", &say)?;
    let params = DeformParams {
        coordinates: args.coords,
        precision: args.precision,
    };
    refuse_misplaced(&args.model, &model, &args.cage, &cage, BIND_USAGE)?;
    let weights = bind_weights(
        (&args.model, &model),
        (&args.cage, &cage),
        &params,
        Fallback::Refuse,
        &say,
    )?;
    weights
        .write(&args.output)
        .map_err(|e| failure(&args.output, e))?;
    say(format!("wrote     {}", args.output.display()));
    Ok(())
}

/// `path` with ".K" before its extension.
fn numbered(path: &Path, k: usize) -> PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let name = match path.extension() {
        Some(e) => format!("{stem}.{k}.{}", e.to_string_lossy()),
        None => format!("{stem}.{k}"),
    };
    path.with_file_name(name)
}

/// A failure to pose the model with `weights_file`'s weights (when they were read from one)
/// and the pose `to`. Weights read from a file that give a vertex out of range come from a
/// damaged file (the fuzz harness's bit flips) or a pose too large for them: bad input, not
/// the tool's failure it is when the weights were computed here.
fn apply_failure(e: DeformError, weights_file: Option<&Path>, to: Option<&Path>) -> Failure {
    let pose = to.map_or("the rest cage it holds".to_string(), |p| {
        format!("the pose {}", p.display())
    });
    match (&e, weights_file) {
        (DeformError::NonFinite(why), Some(path)) => Failure::input(format!(
            "{}: with {pose}, the weights give a vertex out of range ({why}): the file may be damaged (bind again), or the pose too large",
            path.display()
        )),
        _ => failure(to.or(weights_file).unwrap_or(Path::new("weights")), e),
    }
}

const BIND_USAGE: &str = "bind MODEL --cage REST -o WEIGHTS";
const DEFORM_USAGE: &str = "deform MODEL --cage REST --to DEFORMED... -o OUT";

/// Refuses a MODEL that is the rest cage or a pose of it (the cage's vertex count and
/// triangles, and not within the cage's bounding box), and a model and cage given the other way
/// round ([`refuse_swapped`], with more than [`SWAP_RATIO`] times MODEL's vertices).
fn refuse_misplaced(
    model_path: &Path,
    model: &Mesh,
    cage_path: &Path,
    cage: &Mesh,
    usage: &str,
) -> Result<(), Failure> {
    let same_mesh =
        model.positions().len() == cage.positions().len() && model.triangles() == cage.triangles();
    // A model may have the cage's triangles only if the cage holds it (a cube in a cube).
    if same_mesh && (model.positions() == cage.positions() || !crate::check::within(cage, model)) {
        return Err(Failure::input(format!(
            "{}: MODEL has the vertices and triangles of the cage {}: it is the cage or a pose \
             of it, not the model (obbcage {usage})",
            model_path.display(),
            cage_path.display()
        )));
    }
    // A model has many times its cage's vertices; a cage posed by another cage (an artist's,
    // finer than ours and within it) may have fewer than that cage, and is no swap.
    if cage.positions().len() <= SWAP_RATIO * model.positions().len() {
        return Ok(());
    }
    refuse_swapped(model_path, model, cage_path, cage, usage)
}

/// How many times MODEL's vertices a cage within MODEL's bounding box must have for the two
/// to look swapped (ours: Homer has 93 times its cage's, an artist's cage twice ours).
const SWAP_RATIO: usize = 4;

const NEEDS_INPUTS: &str =
    "deform needs MODEL and --cage REST, or --weights WEIGHTS from obbcage bind";

/// `obbcage deform`: the weights (computed, or read), then each pose.
pub(crate) fn deform(args: &DeformArgs) -> Result<(), Failure> {
    let gltf = matches!(
        io::Format::from_path(&args.output),
        Ok(io::Format::Glb | io::Format::Gltf)
    );
    if let Some(fps) = args.animate {
        if !gltf {
            return Err(Failure::input(format!(
                "{}: --animate makes a glTF animation: give OUT as .glb or .gltf",
                args.output.display()
            )));
        }
        // Within these bounds every frame's time is a finite single-precision number.
        if !(1e-3..=1e6).contains(&fps) {
            return Err(Failure::input(format!(
                "--animate {fps}: expected a number of poses a second from 0.001 to 1000000"
            )));
        }
    }
    let name = |path: &Path, k: usize| {
        if args.to.len() == 1 || (gltf && path == args.output) {
            path.to_path_buf()
        } else {
            numbered(path, k + 1)
        }
    };
    let inputs: Vec<&PathBuf> = args
        .model
        .iter()
        .chain(&args.cage)
        .chain(&args.weights)
        .chain(&args.to)
        .collect();
    for k in 0..args.to.len() {
        let out = name(&args.output, k);
        for input in &inputs {
            check_output(&out, input, "output", false)?;
        }
    }
    let preview_params =
        crate::args::preview_params(args.preview_width, args.preview_height, &args.preview_views);
    if let Some(p) = &args.preview {
        preview::check_png_path(p).map_err(|e| Failure::input(e.to_string()))?;
        let half = PreviewParams {
            width: preview_params.width / 2,
            ..preview_params.clone()
        };
        half.validate().map_err(|e| {
            Failure::input(format!(
                "{}: {e} (half of --preview-width is one pose's)",
                p.display()
            ))
        })?;
    }
    if args.weights.is_none() && (args.model.is_none() || args.cage.is_none()) {
        if args.model.is_none() && args.to.len() > 1 {
            // `--to` takes every file after it: a MODEL given last is read as one more pose.
            return Err(Failure::input(format!(
                "{NEEDS_INPUTS}; --to takes every file after it as a pose, so if {} is MODEL, \
                 put it before --to ({DEFORM_USAGE})",
                args.to[args.to.len() - 1].display()
            )));
        }
        return Err(Failure::input(NEEDS_INPUTS));
    }
    if let Some(p) = &args.preview {
        for k in 0..args.to.len() {
            check_output_path(&name(p, k), args.model.as_deref().unwrap_or(p), "preview")?;
        }
    }
    let say = |line: String| {
        if !args.quiet {
            eprintln!("{line}");
        }
    };

    let model_file = match &args.model {
        Some(path) => Some(load_model(path, &say)?),
        None => None,
    };
    let model = args
        .model
        .as_deref()
        .zip(model_file.as_ref().map(io::ModelFile::mesh));
    let cage = match &args.cage {
        Some(path) => Some((path.as_path(), load(path, "cage", &say)?)),
        None => None,
    };
    let weights = match &args.weights {
        Some(path) => {
            let t = Instant::now();
            let w = Weights::read(path).map_err(|e| failure(path, e))?;
            if let Some((model_path, m)) = &model {
                w.check_model(m).map_err(|e| failure(model_path, e))?;
            }
            if let Some((cage_path, c)) = &cage {
                w.check_cage(c).map_err(|e| failure(cage_path, e))?;
            }
            say(format!(
                "weights   {}: {} coordinates of {} model vertices in a cage of {} vertices  ({:.3} s)",
                path.display(),
                w.coordinates().name(),
                w.model_vertices(),
                w.rest_cage().positions().len(),
                t.elapsed().as_secs_f64()
            ));
            w
        }
        None => {
            let (Some((model_path, m)), Some((cage_path, c))) = (&model, &cage) else {
                return Err(Failure::input(NEEDS_INPUTS));
            };
            refuse_misplaced(model_path, m, cage_path, c, DEFORM_USAGE)?;
            let params = DeformParams {
                coordinates: args.coords.unwrap_or(Coordinates::Green),
                precision: Precision::F64,
            };
            // Without --coords, a model not inside the cage is bound with mean value
            // coordinates (`Fallback::MeanValue`).
            let fallback = if args.coords.is_none() {
                Fallback::MeanValue
            } else {
                Fallback::Refuse
            };
            bind_weights((model_path, m), (cage_path, c), &params, fallback, &say)?
        }
    };
    let rest_model = match model {
        Some((_, m)) => m.clone(),
        // The weights hold the model's triangles; its rest positions are the rest cage's pose.
        None => weights
            .apply(weights.rest_cage())
            .map_err(|e| apply_failure(e, args.weights.as_deref(), None))?,
    };
    // Every pose is read and checked before any output is written.
    let mut poses = Vec::new();
    for to in &args.to {
        let posed_cage = load(to, "posed cage", &say)?;
        weights
            .check_pose(&posed_cage)
            .map_err(|e| failure(to, e))?;
        poses.push(posed_cage);
    }
    let mut posed_models = Vec::new();
    for (k, (to, posed_cage)) in args.to.iter().zip(&poses).enumerate() {
        let t = Instant::now();
        let posed = weights
            .apply(posed_cage)
            .map_err(|e| apply_failure(e, args.weights.as_deref(), Some(to)))?;
        let seconds = t.elapsed().as_secs_f64();
        let out = name(&args.output, k);
        if let Some(p) = &args.preview {
            let image = preview::render_pose(
                (&rest_model, weights.rest_cage()),
                (&posed, posed_cage),
                &preview_params,
            )
            .map_err(|e| Failure::input(format!("{}: {e}", p.display())))?;
            let path = name(p, k);
            image.write_png(&path).map_err(|e| Failure {
                code: EXIT_FAILED,
                message: e.to_string(),
            })?;
            say(format!("preview   {}", path.display()));
        }
        if gltf {
            say(format!(
                "pose      {}: {} vertices  (applied in {seconds:.3} s)",
                to.display(),
                posed.positions().len()
            ));
            posed_models.push(posed);
            continue;
        }
        // Given MODEL, its file with the posed positions (OBJ and PLY keep their layout); from
        // the weights alone, the welded model they hold.
        match &model_file {
            Some(file) => file.write_posed(&out, &posed),
            None => io::write_mesh(&out, &posed),
        }
        .map_err(write_failure)?;
        say(format!(
            "wrote     {}: {} vertices, {} triangles  (applied in {seconds:.3} s)",
            out.display(),
            posed.positions().len(),
            posed.triangles().len()
        ));
    }
    if gltf {
        let binary = io::Format::from_path(&args.output).ok() == Some(io::Format::Glb);
        let poses: Vec<&Mesh> = posed_models.iter().collect();
        let bytes = match &model_file {
            Some(file) => file.encode_poses(&poses, args.animate, binary),
            None => io::encode_poses(&rest_model, &poses, args.animate, binary),
        };
        io::write_atomic(&args.output, &bytes).map_err(write_failure)?;
        say(format!(
            "wrote     {}: {} vertices, {} triangles, {} morph target{}{}",
            args.output.display(),
            rest_model.positions().len(),
            rest_model.triangles().len(),
            poses.len(),
            if poses.len() == 1 { "" } else { "s" },
            args.animate.map_or(String::new(), |fps| format!(
                ", animated at {fps} poses a second"
            ))
        ));
        // The targets carry positions only: a viewer shades the poses with the rest pose's
        // normals and tangents unless it recomputes them.
        eprintln!(
            "obbcage: note: {}: the morph targets move positions only; the poses' normals and tangents are the rest pose's, for a viewer that does not recompute them",
            args.output.display()
        );
    }
    Ok(())
}
