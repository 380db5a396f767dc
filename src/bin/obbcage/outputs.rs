//! The files of a run: each checked before any work (a known format, never the input), and
//! written atomically, the preview drawn before anything is written.

use crate::{Failure, EXIT_FAILED};
use obbcage::io::{self, Format};
use obbcage::preview::{self, PreviewParams};
use obbcage::report::{obbs_json, solids_mesh};
use obbcage::{Cage, Mesh};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Refuses an output that would overwrite the input or that has no known format, before any work.
pub(crate) fn check_output(
    path: &Path,
    model: &Path,
    what: &str,
    json_ok: bool,
) -> Result<(), Failure> {
    let json = json_ok
        && path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if !(json || Format::from_path(path).is_ok_and(Format::has_faces)) {
        let expected = if json_ok {
            ".json, .obj, .off, .ply, .stl, .glb or .gltf"
        } else {
            ".obj, .off, .ply, .stl, .glb or .gltf"
        };
        return Err(Failure::input(format!(
            "{}: unknown {what} format (expected {expected})",
            path.display()
        )));
    }
    check_output_path(path, model, what)
}

/// Refuses a report name that does not end in .json.
pub(crate) fn check_json_name(path: &Path) -> Result<(), Failure> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        Ok(())
    } else {
        Err(Failure::input(format!(
            "{}: the report is JSON; name it FILE.json",
            path.display()
        )))
    }
}

/// Refuses an output path that names the input model, or that cannot be written (a folder, a
/// folder that does not exist, one without write permission), before any work.
pub(crate) fn check_output_path(path: &Path, model: &Path, what: &str) -> Result<(), Failure> {
    let same = match (path.canonicalize(), model.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(Failure::input(format!(
            "{}: the {what} would overwrite the input model",
            path.display()
        )));
    }
    check_writable(path, what)
}

/// Refuses a path the output cannot be written to, by creating (and removing) a file beside
/// it: outputs are written to a temporary name in the same folder and renamed into place, so
/// that is the test that counts.
pub(crate) fn check_writable(path: &Path, what: &str) -> Result<(), Failure> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static PROBES: AtomicUsize = AtomicUsize::new(0);
    let refuse = |why: String| {
        Failure::input(format!(
            "{}: cannot write the {what}: {why}",
            path.display()
        ))
    };
    if path.is_dir() {
        return Err(refuse("it is a folder".into()));
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(refuse(format!(
            "the folder {} does not exist",
            folder.display()
        )));
    }
    let probe = folder.join(format!(
        ".obbcage-probe-{}-{}",
        std::process::id(),
        PROBES.fetch_add(1, Ordering::Relaxed)
    ));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(refuse(format!(
            "the folder {} is not writable ({})",
            folder.display(),
            io_reason(&e)
        ))),
    }
}

/// An I/O error's reason without the "(os error N)" tail.
fn io_reason(e: &std::io::Error) -> String {
    let text = e.to_string();
    match text.find(" (os error") {
        Some(at) => text[..at].to_string(),
        None => text,
    }
}

pub(crate) fn default_output(model: &Path) -> PathBuf {
    let stem = model
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    PathBuf::from(format!("{stem}.cage.obj"))
}

pub(crate) fn failed_name(output: &Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "obj".into());
    output.with_file_name(format!("{stem}.FAILED.{ext}"))
}

/// `path` with ".levelK" before its extension: the file of level `k` of `--levels`.
pub(crate) fn level_path(path: &Path, k: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match path.extension() {
        Some(ext) => path.with_file_name(format!("{stem}.level{k}.{}", ext.to_string_lossy())),
        None => path.with_file_name(format!("{stem}.level{k}")),
    }
}

/// The files one cage goes to.
pub(crate) struct Targets {
    pub(crate) cage: PathBuf,
    pub(crate) obbs: Vec<PathBuf>,
    pub(crate) preview: Option<PathBuf>,
}

/// What the files are made from, beside the cage: the model and how to draw the preview.
pub(crate) struct Sources<'a> {
    pub(crate) model: &'a Mesh,
    pub(crate) preview: &'a PreviewParams,
}

pub(crate) fn write_failure(e: io::WriteError) -> Failure {
    Failure {
        code: EXIT_FAILED,
        message: e.to_string(),
    }
}

/// Writes a verified cage, its boxes and its preview, each file atomically. The preview is
/// drawn before anything is written, so that no step can fail between two outputs.
pub(crate) fn write_cage(
    cage: &Cage,
    targets: &Targets,
    sources: &Sources,
    say: &impl Fn(String),
) -> Result<(), Failure> {
    let t = Instant::now();
    let picture = match &targets.preview {
        Some(p) => Some((p, draw(sources.model, cage, sources.preview)?)),
        None => None,
    };
    let draw_time = t.elapsed().as_secs_f64();
    io::write_mesh(&targets.cage, &cage.mesh).map_err(write_failure)?;
    for o in &targets.obbs {
        if o.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            io::write_atomic(o, obbs_json(cage).as_bytes()).map_err(write_failure)?;
        } else {
            io::write_mesh(o, &solids_mesh(&cage.solids)).map_err(write_failure)?;
        }
    }
    if let Some((p, png)) = &picture {
        io::write_atomic(p, png).map_err(write_failure)?;
        let params = sources.preview;
        say(format!(
            "preview   {}: {} x {} pixels, {} view(s), {} KB  ({:.3} s)",
            p.display(),
            params.width,
            params.height,
            params.views.len(),
            png.len().div_ceil(1024),
            draw_time
        ));
    }
    Ok(())
}

/// Writes a failed cage, and its preview if one was asked for, under names that say so
/// (`--keep-failed`); returns the phrase naming them.
pub(crate) fn keep_failed(
    cage: &Cage,
    targets: &Targets,
    sources: &Sources,
) -> Result<String, Failure> {
    let path = failed_name(&targets.cage);
    let picture = match &targets.preview {
        Some(p) => Some((failed_name(p), draw(sources.model, cage, sources.preview)?)),
        None => None,
    };
    io::write_mesh(&path, &cage.mesh).map_err(write_failure)?;
    let mut kept = path.display().to_string();
    if let Some((p, png)) = picture {
        io::write_atomic(&p, &png).map_err(write_failure)?;
        kept = format!("{kept}, and its preview, as {}", p.display());
    }
    Ok(kept)
}

/// The preview of `cage` as the bytes of a PNG file.
pub(crate) fn draw(model: &Mesh, cage: &Cage, params: &PreviewParams) -> Result<Vec<u8>, Failure> {
    let image = preview::render_cage(model, cage, params).map_err(|e| Failure {
        code: EXIT_FAILED,
        message: format!("preview: {e}"),
    })?;
    Ok(image.encode_png())
}
