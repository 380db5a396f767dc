//! Time and memory against the model's size: a shipped model subdivided in memory (midpoint,
//! 4-to-1) to about 0.5, 2 and 8 million triangles, each run through this build's `obbcage
//! generate` and, in the same run, a baseline binary (the release before).
//!
//! ```text
//! cargo build --release && cargo run --release --example scale -- \
//!     [--baseline PATH] [--runs 3] [--sizes 0.5M,2M,8M] [--model horse.off] [--binary PATH]
//! ```
//!
//! Each size is the subdivision level whose triangle count is nearest the size asked for (by
//! ratio): the horse's 39,698 triangles give 0.64, 2.54 and 10.2 million, so each size is
//! measured on a larger model than it names. The subdivided model is written once as binary PLY into a
//! scratch folder and read by every run from there, so `load` is the reading of a real file.
//!
//! Every run is a child process; its stage times are the ones it prints (one line per stage,
//! on stderr), `wall` is the whole process (start to exit: reading, every stage, writing), and
//! `MiB` its peak resident set as the kernel accounts it (`ru_maxrss` of `wait4`), also in bytes
//! per model triangle (`B/tri`). Each figure is the median over `--runs` runs, the binaries
//! taking turns run by run (so that a busy moment of the shared machine falls on both). `same`
//! says whether the baseline's cage file and ours are byte-identical. `--binary` defaults to the
//! `obbcage` next to this example (`target/release/obbcage`: build it first). `--write DIR`
//! only writes the subdivided models there (for a profiler), and runs nothing.

use obbcage::io::write_mesh;
use obbcage::mesh::Mesh;
use obbcage_support::examples::median;
use obbcage_support::models;
use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The stages whose times a run prints, in the order of its lines.
const STAGES: [&str; 8] = [
    "load", "voxelize", "tree", "merge", "handles", "union", "improve", "verify",
];

#[derive(Clone)]
/// One child run: its stage times (seconds, in the order of [`STAGES`]), its wall time and its
/// peak resident set (bytes).
struct Run {
    stages: [f64; STAGES.len()],
    wall: f64,
    peak: f64,
}

/// The model subdivided once: every edge split at its midpoint, every triangle into four.
fn subdivide(mesh: &Mesh) -> Mesh {
    let mut positions = mesh.positions().to_vec();
    let mut midpoint: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.triangles().len() * 2);
    let mut split = |a: u32, b: u32, positions: &mut Vec<[f64; 3]>| -> u32 {
        let key = (a.min(b), a.max(b));
        *midpoint.entry(key).or_insert_with(|| {
            let (p, q) = (positions[a as usize], positions[b as usize]);
            positions.push([
                0.5 * (p[0] + q[0]),
                0.5 * (p[1] + q[1]),
                0.5 * (p[2] + q[2]),
            ]);
            (positions.len() - 1) as u32
        })
    };
    let mut triangles = Vec::with_capacity(mesh.triangles().len() * 4);
    for &[a, b, c] in mesh.triangles() {
        let ab = split(a, b, &mut positions);
        let bc = split(b, c, &mut positions);
        let ca = split(c, a, &mut positions);
        triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    Mesh::new(positions, triangles).expect("a subdivided valid mesh is valid")
}

/// Parses a size such as `0.5M`, `2M`, `800k` or `1500000` into triangles.
fn parse_size(s: &str) -> usize {
    let (number, unit) = match s.as_bytes().last() {
        Some(b'M' | b'm') => (&s[..s.len() - 1], 1e6),
        Some(b'k' | b'K') => (&s[..s.len() - 1], 1e3),
        _ => (s, 1.0),
    };
    let x: f64 = number
        .parse()
        .unwrap_or_else(|_| panic!("--sizes: {s} is not a size (e.g. 0.5M, 800k)"));
    (x * unit) as usize
}

/// Runs `binary generate model` once as a child process and reads its lines and peak.
fn run_once(binary: &Path, model: &Path, cage: &Path) -> Result<Run, String> {
    let start = Instant::now();
    let mut child = Command::new(binary)
        .arg("generate")
        .arg(model)
        .arg("-o")
        .arg(cage)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", binary.display()))?;
    let mut out = String::new();
    let mut err = String::new();
    let _ = child.stdout.take().expect("piped").read_to_string(&mut out);
    let _ = child.stderr.take().expect("piped").read_to_string(&mut err);
    let mut status = 0;
    // SAFETY: the rusage is plain data that wait4 fills; the pid is our own child, not yet
    // reaped (std's wait is never called on it).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    if unsafe { libc::wait4(pid, &mut status, 0, &mut usage) } != pid {
        return Err(format!("wait4: {}", std::io::Error::last_os_error()));
    }
    let wall = start.elapsed().as_secs_f64();
    if !(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0) {
        let line = err.lines().next().unwrap_or("").to_string();
        return Err(format!("{} failed: {line}", binary.display()));
    }
    let mut stages = [0.0; STAGES.len()];
    // The stage lines go to stderr (stdout is kept for --json).
    for line in err.lines().chain(out.lines()) {
        let name = line.split_whitespace().next().unwrap_or("");
        let Some(i) = STAGES.iter().position(|s| *s == name) else {
            continue;
        };
        // Each stage line ends with "(X s)".
        let seconds = line
            .rsplit_once('(')
            .and_then(|(_, t)| t.strip_suffix(" s)"))
            .and_then(|t| t.parse::<f64>().ok());
        stages[i] += seconds.ok_or_else(|| format!("no time in the line {line:?}"))?;
    }
    Ok(Run {
        stages,
        wall,
        // ru_maxrss is in KiB on Linux.
        peak: usage.ru_maxrss as f64 * 1024.0,
    })
}

/// The medians of `runs`, or the first failure.
fn medians(runs: &[Result<Run, String>]) -> Result<Run, String> {
    let all = runs.iter().cloned().collect::<Result<Vec<Run>, String>>()?;
    let med = |f: &dyn Fn(&Run) -> f64| median(all.iter().map(f).collect());
    Ok(Run {
        stages: std::array::from_fn(|i| med(&|r| r.stages[i])),
        wall: med(&|r| r.wall),
        peak: med(&|r| r.peak),
    })
}

fn main() {
    let usage =
        "--baseline PATH, --binary PATH, --runs N, --sizes 0.5M,2M,8M, --model FILE, --write DIR";
    let mut runs_per_binary = 3;
    let mut sizes = vec![500_000, 2_000_000, 8_000_000];
    let mut model_file = "horse.off".to_string();
    let mut baseline: Option<PathBuf> = None;
    let mut write_only: Option<PathBuf> = None;
    let exe = std::env::current_exe().expect("the example's own path");
    // target/release/examples/scale -> target/release/obbcage
    let mut binary = exe
        .parent()
        .and_then(Path::parent)
        .map(|d| d.join("obbcage"))
        .expect("the example lives in target/*/examples");
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args
            .next()
            .unwrap_or_else(|| panic!("{flag} needs a value; use {usage}"));
        match flag.as_str() {
            "--runs" => runs_per_binary = value.parse::<usize>().expect("--runs N").max(1),
            "--sizes" => sizes = value.split(',').map(parse_size).collect(),
            "--model" => model_file = value,
            "--baseline" => baseline = Some(value.into()),
            "--binary" => binary = value.into(),
            "--write" => write_only = Some(value.into()),
            _ => panic!("unknown argument {flag}; use {usage}"),
        }
    }
    let model_path = {
        let p = PathBuf::from(&model_file);
        if p.exists() {
            p
        } else {
            models().join(&model_file)
        }
    };
    let base = obbcage::io::read_mesh(&model_path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", model_path.display()));
    let scratch = write_only.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("obbcage-scale-{}", std::process::id()))
    });
    std::fs::create_dir_all(&scratch).expect("a scratch folder");

    let mut binaries = vec![("ours", binary)];
    if let Some(b) = baseline {
        binaries.insert(0, ("baseline", b));
    }
    println!(
        "{} ({} triangles) subdivided; median of {runs_per_binary} runs; seconds; peak resident set",
        model_file,
        base.triangles().len()
    );
    println!(
        "{:>10} {:<8} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>6} {:>5} {:>4}",
        "triangles",
        "binary",
        "load",
        "voxel",
        "tree",
        "merge",
        "handle",
        "union",
        "improv",
        "verify",
        "wall",
        "MiB",
        "B/tri",
        "same"
    );
    for size in sizes {
        // The level nearest the size by ratio.
        let mut mesh = base.clone();
        let ratio = |n: usize| ((n as f64) / (size as f64)).ln().abs();
        while ratio(mesh.triangles().len() * 4) < ratio(mesh.triangles().len()) {
            mesh = subdivide(&mesh);
        }
        let triangles = mesh.triangles().len();
        let file = scratch.join(format!("model-{triangles}.ply"));
        write_mesh(&file, &mesh).expect("the scratch model written");
        drop(mesh);
        if write_only.is_some() {
            println!("wrote {}", file.display());
            continue;
        }
        let cage = |name: &str| scratch.join(format!("cage-{name}-{triangles}.obj"));
        let mut runs: Vec<Vec<Result<Run, String>>> = vec![Vec::new(); binaries.len()];
        for _ in 0..runs_per_binary {
            for ((name, binary), runs) in binaries.iter().zip(&mut runs) {
                runs.push(run_once(binary, &file, &cage(name)));
            }
        }
        let first = std::fs::read(cage(binaries[0].0)).ok();
        for ((name, _), runs) in binaries.iter().zip(&runs) {
            let same = match (binaries.len(), &first, std::fs::read(cage(name))) {
                (1, _, _) | (_, None, _) | (_, _, Err(_)) => String::new(),
                (_, Some(first), Ok(bytes)) => (*first == bytes).to_string(),
            };
            match medians(runs) {
                Ok(r) => {
                    let s = r.stages;
                    println!(
                        "{triangles:>10} {name:<8} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>7.2} {:>6.0} {:>5.0} {:>4}",
                        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7],
                        r.wall,
                        r.peak / (1024.0 * 1024.0),
                        r.peak / triangles as f64,
                        same,
                    );
                }
                Err(e) => println!("{triangles:>10} {name:<8} {e}"),
            }
        }
        let _ = std::fs::remove_file(&file);
    }
    if write_only.is_none() {
        let _ = std::fs::remove_dir_all(&scratch);
    }
}
