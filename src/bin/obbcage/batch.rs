//! `obbcage batch`: many models, each in its own `obbcage generate` process, so that a panic,
//! an abort inside CGAL, an exhausted memory or a hang costs that model only. Every model's end
//! is a line of `results.jsonl` at once (see [`crate::results`]); `--resume` goes on from it,
//! and `--shard K/N` splits the inputs between machines without a scheduler of our own.

use crate::args::{params, PipelineArgs};
use crate::child::{self, Ending, Limits};
use crate::results::{self, Line, Record, Status, RESULTS};
use crate::{Failure, EXIT_FAILED};
use clap::parser::ValueSource;
use clap::{ArgMatches, Args, CommandFactory};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The extensions a folder is searched for.
const MESH_EXTENSIONS: [&str; 6] = ["obj", "off", "ply", "stl", "glb", "gltf"];

/// Names a program to run instead of this one for each model (tests use it to stand in a
/// child that crashes or hangs; a user may wrap the tool, under `nice` say).
pub(crate) const CHILD_VARIABLE: &str = "OBBCAGE_BATCH_CHILD";

#[derive(Args)]
pub(crate) struct BatchArgs {
    /// Models, folders (searched recursively for .obj, .off, .ply, .stl, .glb and .gltf files), or @LIST
    /// (a text file with one path per line; blank lines and lines starting with # are skipped)
    #[arg(value_name = "INPUT", required_unless_present = "summary")]
    pub(crate) inputs: Vec<String>,

    /// Where the cages (STEM.cage.obj), the reports (STEM.report.json), the logs (STEM.log)
    /// and results.jsonl go; created if missing
    #[arg(long, value_name = "DIR", required_unless_present = "summary")]
    pub(crate) out_dir: Option<PathBuf>,

    /// Models run at once [default: the number of cores]
    #[arg(long, value_name = "N")]
    pub(crate) jobs: Option<usize>,

    /// Seconds a model may run before it is killed (status "timeout")
    #[arg(long, value_name = "S", default_value_t = 300.0)]
    pub(crate) timeout: f64,

    /// Address space each model may use, in MiB; past it its allocations fail (status
    /// "failed" or "crashed") instead of the machine's memory running out [default: no cap]
    #[arg(long, value_name = "MIB")]
    pub(crate) max_memory: Option<u64>,

    /// Go on with DIR/results.jsonl: skip every input recorded there with the same size and
    /// hash, except those that timed out or crashed, which are run again
    #[arg(long)]
    pub(crate) resume: bool,

    /// Run only inputs K, K+N, K+2N, ... of the sorted input list (K from 0), e.g.
    /// --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<String>,

    /// Keep cages that fail verification, as STEM.cage.FAILED.obj
    #[arg(long)]
    pub(crate) keep_failed: bool,

    /// A cage over --max-vertices is a failure (each model as `generate --strict-budget`)
    #[arg(long, requires = "max_vertices")]
    pub(crate) strict_budget: bool,

    /// Print the summary of the results.jsonl files in these folders (the shards of one
    /// batch, say) and exit: 0 when every input is ok, else 1
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["inputs", "out_dir", "resume", "shard"])]
    pub(crate) summary: Vec<PathBuf>,

    /// The flags of `generate`, passed on to each model's run.
    #[command(flatten)]
    pub(crate) pipeline: PipelineArgs,
}

/// One input of the batch: its path as listed and the stem its files are named by.
#[derive(Debug, Clone)]
struct Input {
    path: String,
    stem: String,
}

pub(crate) fn batch(args: &BatchArgs, matches: &ArgMatches) -> Result<(), Failure> {
    if !args.summary.is_empty() {
        return summary_only(&args.summary);
    }
    let out_dir = args.out_dir.clone().expect("clap requires --out-dir");
    // The flags are checked once here, not once per model.
    let pipeline = params(&args.pipeline, matches)?;
    pipeline
        .validate()
        .map_err(|e| Failure::input(e.to_string()))?;
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(Failure::input(format!(
            "--timeout {}: expected a number of seconds > 0",
            args.timeout
        )));
    }
    let jobs = match args.jobs {
        Some(0) => return Err(Failure::input("--jobs 0: expected at least 1")),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    // The batch's own outputs are never inputs, even when DIR is inside a folder searched.
    let out_abs = fs::canonicalize(&out_dir).ok();
    let (all, skipped) = expand(&args.inputs)?;
    if all.is_empty() {
        return Err(Failure::input(nothing_readable(&args.inputs, &skipped)));
    }
    let all: Vec<String> = all
        .into_iter()
        .filter(|p| {
            !out_abs
                .as_ref()
                .is_some_and(|o| fs::canonicalize(p).is_ok_and(|p| p.starts_with(o)))
        })
        .collect();
    let all = named(all);
    let inputs: Vec<Input> = match shard {
        Some((k, n)) => all.into_iter().skip(k).step_by(n).collect(),
        None => all,
    };
    fs::create_dir_all(&out_dir).map_err(|e| {
        Failure::input(format!(
            "{}: cannot create the folder: {e}",
            out_dir.display()
        ))
    })?;
    let record_path = out_dir.join(RESULTS);
    let earlier = if args.resume && record_path.exists() {
        results::read(std::slice::from_ref(&out_dir)).map_err(|e| Failure::input(e.to_string()))?
    } else if !args.resume && fs::metadata(&record_path).is_ok_and(|m| m.len() > 0) {
        return Err(Failure::input(format!(
            "{}: a batch already recorded here; add --resume to go on with it, or choose another --out-dir",
            record_path.display()
        )));
    } else {
        BTreeMap::new()
    };
    let record = Record::open(&out_dir)
        .map_err(|e| Failure::input(format!("{}: cannot write: {e}", record_path.display())))?;

    // What is done already, and what is left, the largest files first: the longest runs start
    // early, so no job is left alone with one at the end.
    // A record stands for a run of the same file with the same flags; a model recorded with
    // other flags is run again, and the line says so.
    let mut forwarded = forwarded(matches);
    let params_hash = params_hash(&pipeline, &forwarded);
    let mut done: Vec<Line> = Vec::new();
    let mut todo: Vec<(Input, Option<(u64, String)>)> = Vec::new();
    let mut reflagged = 0;
    for input in inputs {
        let content = fingerprint(Path::new(&input.path));
        match (earlier.get(&input.path), &content) {
            (Some(line), Some((bytes, hash)))
                if !line.status.retried()
                    && line.bytes == Some(*bytes)
                    && line.hash.as_deref() == Some(hash.as_str()) =>
            {
                if line.params_hash.as_deref() == Some(params_hash.as_str()) {
                    done.push(line.clone())
                } else {
                    reflagged += 1;
                    todo.push((input, content))
                }
            }
            _ => todo.push((input, content)),
        }
    }
    todo.sort_by(|a, b| {
        let size = |x: &(Input, Option<(u64, String)>)| x.1.as_ref().map_or(0, |c| c.0);
        size(b).cmp(&size(a)).then(a.0.path.cmp(&b.0.path))
    });

    // Several models at once keep the cores busy already: each gets one thread, unless asked.
    if jobs > 1 && matches.value_source("threads") != Some(ValueSource::CommandLine) {
        forwarded.extend(["--threads".into(), "1".into()]);
    }
    let runner = Runner {
        params_hash,
        exe: std::env::var_os(CHILD_VARIABLE).map_or_else(
            || std::env::current_exe().expect("the running program has a path"),
            PathBuf::from,
        ),
        out_dir: out_dir.clone(),
        forwarded,
        limits: Limits {
            timeout: Duration::from_secs_f64(args.timeout),
            memory_bytes: args.max_memory.map(|m| m * 1024 * 1024),
        },
    };
    let start = Instant::now();
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len}  {elapsed} elapsed, ETA {eta}  {msg}")
            .expect("a valid template"),
    );
    if !done.is_empty() || reflagged > 0 {
        let line = format!(
            "resume    {} of {} inputs already recorded in {}{}",
            done.len(),
            done.len() + todo.len(),
            record_path.display(),
            if reflagged > 0 {
                format!("; {reflagged} recorded with other flags, run again with these")
            } else {
                String::new()
            }
        );
        // A hidden bar (no terminal) prints nothing: the line goes to standard error then.
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
    }
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let shared = Mutex::new((record, Vec::<Line>::new(), None::<String>));
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(todo.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some((input, content)) = todo.get(i) else {
                    break;
                };
                let line = runner.run(input, content.clone());
                let k = finished.fetch_add(1, Ordering::SeqCst) + 1;
                let text = format!(
                    "[{k}/{}] {:<9} {}  {:.2} s{}",
                    todo.len(),
                    line.status.name(),
                    line.input,
                    line.seconds,
                    line.message
                        .as_ref()
                        .filter(|_| line.status != Status::Ok)
                        .map_or(String::new(), |m| format!("  {m}"))
                );
                let mut guard = shared.lock().expect("no thread panics holding the lock");
                let (record, lines, write_error) = &mut *guard;
                if let Err(e) = record.append(&line) {
                    write_error.get_or_insert(format!("{}: {e}", record_path.display()));
                }
                lines.push(line);
                if bar.is_hidden() {
                    eprintln!("{text}");
                } else {
                    bar.println(text);
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    let (_, ran, write_error) = shared.into_inner().expect("no thread panicked");
    if let Some(e) = write_error {
        return Err(Failure {
            code: EXIT_FAILED,
            message: format!("could not record every result: {e}"),
        });
    }
    let lines: Vec<Line> = done.into_iter().chain(ran).collect();
    println!("{}", results::summary(&lines));
    println!(
        "batch     {} run, {} skipped as recorded, {:.1} s with {jobs} job(s); results in {}",
        finished.load(Ordering::SeqCst),
        lines.len() - finished.load(Ordering::SeqCst),
        start.elapsed().as_secs_f64(),
        record_path.display()
    );
    all_ok(&lines)
}

/// Exit 0 when every line is `ok`, else 1 with the count of the others.
fn all_ok(lines: &[Line]) -> Result<(), Failure> {
    let not_ok = lines.iter().filter(|l| l.status != Status::Ok).count();
    if not_ok == 0 {
        Ok(())
    } else {
        Err(Failure {
            code: EXIT_FAILED,
            message: format!(
                "{not_ok} of {} inputs are not ok (see the table)",
                lines.len()
            ),
        })
    }
}

/// `--summary DIR...`: the table of one or many records.
fn summary_only(dirs: &[PathBuf]) -> Result<(), Failure> {
    let lines = results::read(dirs).map_err(|e| Failure::input(e.to_string()))?;
    println!("{}", results::summary(lines.values()));
    all_ok(&lines.into_values().collect::<Vec<_>>())
}

/// Parses `K/N` with 0 <= K < N.
fn parse_shard(spec: &str) -> Result<(usize, usize), Failure> {
    let bad = || {
        Failure::input(format!(
            "--shard {spec:?}: expected K/N with 0 <= K < N, e.g. 0/4 (Slurm: $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT with --array=0-3)"
        ))
    };
    let (k, n) = spec.split_once('/').ok_or_else(bad)?;
    let (k, n) = (
        k.trim().parse::<usize>().map_err(|_| bad())?,
        n.trim().parse::<usize>().map_err(|_| bad())?,
    );
    if k < n {
        Ok((k, n))
    } else {
        Err(bad())
    }
}

/// Why a batch has nothing to run: the inputs, and the extensions of the files the folders
/// held that are not models (with how many of each).
fn nothing_readable(inputs: &[String], skipped: &BTreeMap<String, usize>) -> String {
    let skipped = if skipped.is_empty() {
        "no files".to_string()
    } else {
        let list: Vec<String> = skipped
            .iter()
            .map(|(extension, n)| format!("{extension} ({n})"))
            .collect();
        format!("skipped {}", list.join(", "))
    };
    format!(
        "{}: no readable model ({skipped}); batch reads .{} files",
        inputs.join(" "),
        MESH_EXTENSIONS.join(", .")
    )
}

/// The input paths, sorted and without repeats (files as given, folders searched, lists
/// read), and the extensions of the files in the folders that were left out, with their counts.
fn expand(inputs: &[String]) -> Result<(Vec<String>, BTreeMap<String, usize>), Failure> {
    let mut paths = Vec::new();
    let mut skipped = BTreeMap::new();
    for input in inputs {
        if let Some(list) = input.strip_prefix('@') {
            let text = fs::read_to_string(list)
                .map_err(|e| Failure::input(format!("{list}: cannot read the list: {e}")))?;
            paths.extend(
                text.lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                    .map(str::to_string),
            );
        } else if Path::new(input).is_dir() {
            search(Path::new(input), &mut paths, &mut skipped)
                .map_err(|e| Failure::input(format!("{input}: cannot search the folder: {e}")))?;
        } else if Path::new(input).exists() {
            paths.push(input.clone());
        } else {
            return Err(Failure::input(format!(
                "{input}: no such file or folder (a list is given as @FILE)"
            )));
        }
    }
    paths.sort();
    paths.dedup();
    Ok((paths, skipped))
}

/// Every mesh file under `dir`, recursively; the extensions of the other files counted in
/// `skipped` (`.fbx`, or `(none)`).
fn search(
    dir: &Path,
    out: &mut Vec<String>,
    skipped: &mut BTreeMap<String, usize>,
) -> std::io::Result<()> {
    let mut entries: Vec<PathBuf> = fs::read_dir(dir)?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    entries.sort();
    for path in entries {
        if path.is_dir() {
            search(&path, out, skipped)?;
        } else if path
            .extension()
            .is_some_and(|e| MESH_EXTENSIONS.iter().any(|m| e.eq_ignore_ascii_case(m)))
        {
            out.push(path.to_string_lossy().into_owned());
        } else {
            let extension = path.extension().map_or("(none)".to_string(), |e| {
                format!(".{}", e.to_string_lossy().to_ascii_lowercase())
            });
            *skipped.entry(extension).or_insert(0) += 1;
        }
    }
    Ok(())
}

/// Gives each path the stem its files are named by: the file stem, with "-2", "-3", ... for
/// the second and later inputs of the same stem. Decided on the whole sorted list, so every
/// shard names a model alike.
fn named(paths: Vec<String>) -> Vec<Input> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    paths
        .into_iter()
        .map(|path| {
            let stem = Path::new(&path)
                .file_stem()
                .map_or("model".into(), |s| s.to_string_lossy().into_owned());
            let n = seen.entry(stem.clone()).or_insert(0);
            *n += 1;
            let stem = if *n == 1 { stem } else { format!("{stem}-{n}") };
            Input { path, stem }
        })
        .collect()
}

/// The size and FNV-1a 64 hash of a file, or `None` when it cannot be read.
fn fingerprint(path: &Path) -> Option<(u64, String)> {
    let bytes = fs::read(path).ok()?;
    let mut hash = obbcage::io::Fnv1a::default();
    hash.update(&bytes);
    let hash = hash.finish();
    Some((bytes.len() as u64, format!("fnv1a64:{hash:016x}")))
}

/// The hash of what a model's run depends on besides its file: every parameter in force (the
/// JSON of `params`, so that a flag given at its default value changes nothing; the thread
/// count left out, as it changes no cage) and the flags handed to `generate` that are not
/// parameters (`--keep-failed`, `--strict-budget`).
fn params_hash(params: &obbcage::CageParams, forwarded: &[OsString]) -> String {
    let mut params = params.clone();
    params.execution.threads = 1;
    let mut hash = obbcage::io::Fnv1a::default();
    hash.update(
        serde_json::to_string(&params)
            .expect("plain data serializes")
            .as_bytes(),
    );
    for flag in ["--keep-failed", "--strict-budget"] {
        if forwarded.iter().any(|f| f == flag) {
            hash.update(flag.as_bytes());
        }
    }
    format!("fnv1a64:{:016x}", hash.finish())
}

/// The flags of `generate` given on the batch's command line (the pipeline's and
/// --keep-failed), as `generate` takes them.
fn forwarded(matches: &ArgMatches) -> Vec<OsString> {
    let mut out = Vec::new();
    let command = <crate::args::Cli as CommandFactory>::command();
    let generate = command
        .find_subcommand("generate")
        .expect("generate is a subcommand");
    for arg in generate.get_arguments() {
        let id = arg.get_id().as_str();
        let (Some(long), true) = (
            arg.get_long(),
            matches.try_get_raw(id).is_ok()
                && matches.value_source(id) == Some(ValueSource::CommandLine),
        ) else {
            continue;
        };
        if arg.get_action().takes_values() {
            for value in matches.get_raw(id).into_iter().flatten() {
                out.push(format!("--{long}").into());
                out.push(value.to_os_string());
            }
        } else {
            out.push(format!("--{long}").into());
        }
    }
    out
}

/// What every model's run shares.
struct Runner {
    /// The [`params_hash`] of the batch's flags, recorded with each line.
    params_hash: String,
    exe: PathBuf,
    out_dir: PathBuf,
    forwarded: Vec<OsString>,
    limits: Limits,
}

impl Runner {
    /// Runs one model to its end and makes its line.
    fn run(&self, input: &Input, content: Option<(u64, String)>) -> Line {
        let file = |suffix: &str| self.out_dir.join(format!("{}{suffix}", input.stem));
        let (cage, report, log) = (file(".cage.obj"), file(".report.json"), file(".log"));
        let mut line = Line {
            input: input.path.clone(),
            bytes: content.as_ref().map(|c| c.0),
            hash: content.as_ref().map(|c| c.1.clone()),
            params_hash: Some(self.params_hash.clone()),
            status: Status::BadInput,
            exit_code: None,
            signal: None,
            seconds: 0.0,
            peak_memory_mib: None,
            cage: None,
            report: None,
            log: None,
            metrics: None,
            message: None,
        };
        if content.is_none() {
            line.message = Some(format!("{}: cannot read the file", input.path));
            return line;
        }
        // A run again (on --resume) must not leave an earlier run's files looking like its own.
        for stale in [&cage, &report, &log, &file(".cage.FAILED.obj")] {
            let _ = fs::remove_file(stale);
        }
        let mut command = Command::new(&self.exe);
        command
            .arg("generate")
            .arg(&input.path)
            .arg("-o")
            .arg(&cage)
            .arg("--report")
            .arg(&report)
            .args(&self.forwarded);
        let run = match child::run(command, &log, self.limits) {
            Ok(run) => run,
            Err(e) => {
                line.status = Status::Crashed;
                line.message = Some(format!("could not run {}: {e}", self.exe.display()));
                return line;
            }
        };
        line.seconds = run.seconds;
        line.peak_memory_mib = Some(run.peak_memory_mib);
        line.log = Some(log.to_string_lossy().into_owned());
        let error_line = fs::read_to_string(&log).ok().and_then(|text| {
            text.lines()
                .rev()
                .find_map(|l| l.strip_prefix("obbcage: error: ").map(str::to_string))
        });
        line.status = match run.ending {
            Ending::Exited(0) => Status::Ok,
            Ending::Exited(1) => Status::Failed,
            Ending::Exited(2) => Status::BadInput,
            Ending::Exited(_) | Ending::Signaled(_) => Status::Crashed,
            Ending::TimedOut => Status::Timeout,
        };
        match run.ending {
            Ending::Exited(code) => line.exit_code = Some(code),
            Ending::Signaled(signal) => line.signal = Some(signal),
            Ending::TimedOut => {}
        }
        line.message = match run.ending {
            Ending::TimedOut => Some(format!(
                "killed after the timeout of {} s",
                self.limits.timeout.as_secs_f64()
            )),
            Ending::Signaled(s) => Some(format!("ended by signal {s}")),
            Ending::Exited(101) => Some("panicked (a bug: the log has the message)".into()),
            Ending::Exited(_) => error_line,
        };
        if let Ok(text) = fs::read(&report) {
            line.report = Some(report.to_string_lossy().into_owned());
            line.metrics = serde_json::from_slice::<serde_json::Value>(&text)
                .ok()
                .and_then(|r| r.get("metrics").cloned());
        }
        if line.status == Status::Ok {
            if cage.exists() {
                line.cage = Some(cage.to_string_lossy().into_owned());
            } else {
                line.status = Status::Crashed;
                line.message = Some("exited 0 without writing the cage".into());
            }
        }
        line
    }
}
